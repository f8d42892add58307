//! The rows of the run folder's per-tick CSV files (`truth.csv`, `estimates.csv`) as serde
//! structs, written with the `csv` crate. The column names are the field names; numbers keep the
//! fixed decimals the files always had ([`Fixed`]), so the files are byte for byte what the
//! hand-written writer produced before. Writing a row does not allocate: `csv::Writer::serialize`
//! writes each field into its own buffer (a struct's field names are read for the header only,
//! on the first row), and [`Fixed`] formats into a stack buffer.

use serde::{Serialize, Serializer};
use shm_types::{BodyStateV1, ContactStateV1, GaitStateV1, TerrainEstimateV1, Zeroed};
use sim::{GroundTruth, SimTickOutput, leg_mask};
use std::fmt::Write as _;

/// A number written with `D` decimals (`format!("{:.D$}")`), e.g. `Fixed::<3>(0.5)` -> `0.500`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fixed<const D: usize>(pub f64);

/// Longest formatted number kept on the stack: a physical quantity needs far fewer digits.
const FIXED_CAPACITY: usize = 64;

/// A `fmt::Write` into a fixed array (no allocation); fails once full.
struct StackText {
    buf: [u8; FIXED_CAPACITY],
    len: usize,
}

impl std::fmt::Write for StackText {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        let end = self.len + s.len();
        if end > FIXED_CAPACITY {
            return Err(std::fmt::Error);
        }
        self.buf[self.len..end].copy_from_slice(s.as_bytes());
        self.len = end;
        Ok(())
    }
}

impl<const D: usize> Serialize for Fixed<D> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut text = StackText {
            buf: [0; FIXED_CAPACITY],
            len: 0,
        };
        // Only whole `&str`s are copied in, so the bytes are UTF-8; a number too long for the
        // buffer (|x| > 1e50 or so) is written in serde's shortest form instead.
        match write!(text, "{:.*}", D, self.0) {
            Ok(()) => match std::str::from_utf8(&text.buf[..text.len]) {
                Ok(t) => s.serialize_str(t),
                Err(_) => s.serialize_f64(self.0),
            },
            Err(_) => s.serialize_f64(self.0),
        }
    }
}

fn fixed<const D: usize, const N: usize>(v: [f64; N]) -> [Fixed<D>; N] {
    v.map(Fixed)
}

/// One row of `truth.csv`: the ground truth of one tick.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct TruthRow {
    pub tick: u64,
    pub t_s: Fixed<3>,
    pub x_m: Fixed<6>,
    pub y_m: Fixed<6>,
    pub z_m: Fixed<6>,
    pub roll_rad: Fixed<6>,
    pub pitch_rad: Fixed<6>,
    pub yaw_rad: Fixed<6>,
    pub vx_m_s: Fixed<5>,
    pub vy_m_s: Fixed<5>,
    pub vz_m_s: Fixed<5>,
    pub fz_fr_n: Fixed<3>,
    pub fz_fl_n: Fixed<3>,
    pub fz_rr_n: Fixed<3>,
    pub fz_rl_n: Fixed<3>,
    /// Bit `leg` set: that foot touches the world.
    pub contacts: u8,
    /// Foot-sphere centres (world): the points the contact/terrain estimator fits its plane through.
    pub foot_x_fr_m: Fixed<6>,
    pub foot_y_fr_m: Fixed<6>,
    pub foot_z_fr_m: Fixed<6>,
    pub foot_x_fl_m: Fixed<6>,
    pub foot_y_fl_m: Fixed<6>,
    pub foot_z_fl_m: Fixed<6>,
    pub foot_x_rr_m: Fixed<6>,
    pub foot_y_rr_m: Fixed<6>,
    pub foot_z_rr_m: Fixed<6>,
    pub foot_x_rl_m: Fixed<6>,
    pub foot_y_rl_m: Fixed<6>,
    pub foot_z_rl_m: Fixed<6>,
    pub ground_z_m: Fixed<6>,
    pub height_above_ground_m: Fixed<6>,
    pub trunk_contact: u8,
    pub thigh_contact_mask: u8,
    pub shin_contact_mask: u8,
    pub fallen: u8,
}

impl TruthRow {
    /// The row of a tick's output.
    pub fn new(out: &SimTickOutput) -> TruthRow {
        let t: &GroundTruth = &out.truth;
        let [x, y, z] = fixed(t.base_pos_world_m);
        let [roll, pitch, yaw] = fixed(t.rpy_rad());
        let [vx, vy, vz] = fixed(t.base_v_world_m_s);
        let [fz_fr, fz_fl, fz_rr, fz_rl] = fixed(t.foot_force_world_n.map(|f| f[2]));
        let [fr, fl, rr, rl] = t.foot_pos_world_m.map(fixed::<6, 3>);
        TruthRow {
            tick: out.tick,
            t_s: Fixed(out.sim_time_s),
            x_m: x,
            y_m: y,
            z_m: z,
            roll_rad: roll,
            pitch_rad: pitch,
            yaw_rad: yaw,
            vx_m_s: vx,
            vy_m_s: vy,
            vz_m_s: vz,
            fz_fr_n: fz_fr,
            fz_fl_n: fz_fl,
            fz_rr_n: fz_rr,
            fz_rl_n: fz_rl,
            contacts: leg_mask(&t.foot_contact),
            foot_x_fr_m: fr[0],
            foot_y_fr_m: fr[1],
            foot_z_fr_m: fr[2],
            foot_x_fl_m: fl[0],
            foot_y_fl_m: fl[1],
            foot_z_fl_m: fl[2],
            foot_x_rr_m: rr[0],
            foot_y_rr_m: rr[1],
            foot_z_rr_m: rr[2],
            foot_x_rl_m: rl[0],
            foot_y_rl_m: rl[1],
            foot_z_rl_m: rl[2],
            ground_z_m: Fixed(t.ground_under_trunk_z_m),
            height_above_ground_m: Fixed(t.height_above_ground_m()),
            trunk_contact: u8::from(t.trunk_contact),
            thigh_contact_mask: leg_mask(&t.thigh_contact),
            shin_contact_mask: leg_mask(&t.shin_contact),
            fallen: u8::from(t.fallen()),
        }
    }
}

/// One row of `estimates.csv`: what the estimators published for one tick; a message that was
/// not there is written as zeros with its `_ok` flag 0.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct EstimateRow {
    pub tick: u64,
    pub body_ok: u8,
    pub body_validity: u8,
    pub px_m: Fixed<6>,
    pub py_m: Fixed<6>,
    pub pz_m: Fixed<6>,
    pub vx_m_s: Fixed<6>,
    pub vy_m_s: Fixed<6>,
    pub vz_m_s: Fixed<6>,
    pub roll_rad: Fixed<6>,
    pub pitch_rad: Fixed<6>,
    pub yaw_rad: Fixed<6>,
    pub rel_height_m: Fixed<6>,
    pub contact_ok: u8,
    pub contact_validity: u8,
    pub contact_fr: u8,
    pub contact_fl: u8,
    pub contact_rr: u8,
    pub contact_rl: u8,
    pub prob_fr: Fixed<4>,
    pub prob_fl: Fixed<4>,
    pub prob_rr: Fixed<4>,
    pub prob_rl: Fixed<4>,
    pub early_fr: u8,
    pub early_fl: u8,
    pub early_rr: u8,
    pub early_rl: u8,
    pub late_fr: u8,
    pub late_fl: u8,
    pub late_rr: u8,
    pub late_rl: u8,
    /// Vertical foot force (body z) per leg.
    pub fz_body_n_fr: Fixed<3>,
    pub fz_body_n_fl: Fixed<3>,
    pub fz_body_n_rr: Fixed<3>,
    pub fz_body_n_rl: Fixed<3>,
    pub terrain_ok: u8,
    pub terrain_validity: u8,
    pub plane_a_m: Fixed<6>,
    pub plane_b: Fixed<6>,
    pub plane_c: Fixed<6>,
    pub slope_rad: Fixed<6>,
    pub confidence_feet: u8,
    pub gait_ok: u8,
    pub gait: u8,
    pub mode: u8,
    pub sched_stance_fr: u8,
    pub sched_stance_fl: u8,
    pub sched_stance_rr: u8,
    pub sched_stance_rl: u8,
    /// The frontal force (body x) the blocked-swing reflex reads.
    pub fx_body_n_fr: Fixed<3>,
    pub fx_body_n_fl: Fixed<3>,
    pub fx_body_n_rr: Fixed<3>,
    pub fx_body_n_rl: Fixed<3>,
    pub family: u8,
}

impl EstimateRow {
    /// The row of `tick` from the messages stamped with it.
    pub fn new(
        tick: u64,
        body: Option<&BodyStateV1>,
        contact: Option<&ContactStateV1>,
        terrain: Option<&TerrainEstimateV1>,
        gait: Option<&GaitStateV1>,
    ) -> EstimateRow {
        let b = body.copied().unwrap_or_else(BodyStateV1::zeroed);
        let c = contact.copied().unwrap_or_else(ContactStateV1::zeroed);
        let t = terrain.copied().unwrap_or_else(TerrainEstimateV1::zeroed);
        let g = gait.copied().unwrap_or_else(GaitStateV1::zeroed);
        let [px, py, pz] = fixed(b.p_world_m);
        let [vx, vy, vz] = fixed(b.v_world_m_s);
        let [roll, pitch, yaw] = fixed(b.rpy_rad);
        let [prob_fr, prob_fl, prob_rr, prob_rl] = fixed(c.contact_probability);
        let [fz_fr, fz_fl, fz_rr, fz_rl] = fixed(c.force_body_n.map(|f| f[2]));
        let [fx_fr, fx_fl, fx_rr, fx_rl] = fixed(c.force_body_n.map(|f| f[0]));
        let [plane_a, plane_b, plane_c] = fixed(t.plane_abc);
        EstimateRow {
            tick,
            body_ok: u8::from(body.is_some()),
            body_validity: b.validity,
            px_m: px,
            py_m: py,
            pz_m: pz,
            vx_m_s: vx,
            vy_m_s: vy,
            vz_m_s: vz,
            roll_rad: roll,
            pitch_rad: pitch,
            yaw_rad: yaw,
            rel_height_m: Fixed(b.rel_height_m),
            contact_ok: u8::from(contact.is_some()),
            contact_validity: c.validity,
            contact_fr: c.contact[0],
            contact_fl: c.contact[1],
            contact_rr: c.contact[2],
            contact_rl: c.contact[3],
            prob_fr,
            prob_fl,
            prob_rr,
            prob_rl,
            early_fr: c.early_touchdown[0],
            early_fl: c.early_touchdown[1],
            early_rr: c.early_touchdown[2],
            early_rl: c.early_touchdown[3],
            late_fr: c.late[0],
            late_fl: c.late[1],
            late_rr: c.late[2],
            late_rl: c.late[3],
            fz_body_n_fr: fz_fr,
            fz_body_n_fl: fz_fl,
            fz_body_n_rr: fz_rr,
            fz_body_n_rl: fz_rl,
            terrain_ok: u8::from(terrain.is_some()),
            terrain_validity: t.validity,
            plane_a_m: plane_a,
            plane_b,
            plane_c,
            slope_rad: Fixed(t.slope_rad),
            confidence_feet: t.confidence_feet,
            gait_ok: u8::from(gait.is_some()),
            gait: g.gait,
            mode: g.mode,
            sched_stance_fr: g.scheduled_stance[0],
            sched_stance_fl: g.scheduled_stance[1],
            sched_stance_rr: g.scheduled_stance[2],
            sched_stance_rl: g.scheduled_stance[3],
            fx_body_n_fr: fx_fr,
            fx_body_n_fl: fx_fl,
            fx_body_n_rr: fx_rr,
            fx_body_n_rl: fx_rl,
            family: g.family,
        }
    }
}

/// A CSV writer over a file with a 1 MiB buffer (one write per MiB of rows).
pub fn writer(path: &std::path::Path) -> csv::Result<csv::Writer<std::fs::File>> {
    Ok(csv::WriterBuilder::new()
        .buffer_capacity(1 << 20)
        .from_writer(std::fs::File::create(path)?))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn written<T: Serialize>(rows: &[T]) -> String {
        let mut w = csv::Writer::from_writer(Vec::new());
        for r in rows {
            w.serialize(r).unwrap();
        }
        String::from_utf8(w.into_inner().unwrap()).unwrap()
    }

    /// The header and a row exactly as the hand-written writer produced them (its format
    /// strings: `{:.3}` time and forces, `{:.6}` poses, `{:.5}` speeds).
    #[test]
    fn truth_rows_keep_the_file_format() {
        let mut o = SimTickOutput {
            tick: 7,
            sim_time_s: 0.014,
            ..SimTickOutput::default()
        };
        let t = &mut o.truth;
        t.base_pos_world_m = [1.5, -0.25, 0.3];
        t.base_quat_wxyz = [1.0, 0.0, 0.0, 0.0];
        t.base_v_world_m_s = [0.1, 0.0, -0.2];
        t.foot_force_world_n[0][2] = 10.0;
        t.foot_force_world_n[1][2] = 20.5;
        t.foot_contact = [true, true, false, false];
        t.foot_pos_world_m[3] = [1.25, 0.125, -0.0000004];
        t.ground_under_trunk_z_m = 0.05;
        t.shin_contact[2] = true;
        let text = written(&[TruthRow::new(&o)]);
        let header = "tick,t_s,x_m,y_m,z_m,roll_rad,pitch_rad,yaw_rad,vx_m_s,vy_m_s,vz_m_s,\
            fz_fr_n,fz_fl_n,fz_rr_n,fz_rl_n,contacts,foot_x_fr_m,foot_y_fr_m,foot_z_fr_m,\
            foot_x_fl_m,foot_y_fl_m,foot_z_fl_m,foot_x_rr_m,foot_y_rr_m,foot_z_rr_m,\
            foot_x_rl_m,foot_y_rl_m,foot_z_rl_m,ground_z_m,height_above_ground_m,\
            trunk_contact,thigh_contact_mask,shin_contact_mask,fallen";
        let row = "7,0.014,1.500000,-0.250000,0.300000,0.000000,0.000000,0.000000,\
            0.10000,0.00000,-0.20000,10.000,20.500,0.000,0.000,3,\
            0.000000,0.000000,0.000000,0.000000,0.000000,0.000000,0.000000,0.000000,0.000000,\
            1.250000,0.125000,-0.000000,0.050000,0.250000,0,0,4,0";
        assert_eq!(text, format!("{header}\n{row}\n"));
    }

    /// Missing messages are zeros with their `_ok` flag 0; 54 columns in the file's order.
    #[test]
    fn estimate_rows_keep_the_file_format() {
        let mut c = ContactStateV1::zeroed();
        c.contact = [1, 0, 1, 0];
        c.contact_probability = [0.87654, 0.0, 1.0, 0.5];
        c.force_body_n[1] = [-2.5, 0.0, 40.25];
        let text = written(&[EstimateRow::new(3, None, Some(&c), None, None)]);
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(header.len(), 54);
        assert_eq!(
            &header[..15],
            [
                "tick",
                "body_ok",
                "body_validity",
                "px_m",
                "py_m",
                "pz_m",
                "vx_m_s",
                "vy_m_s",
                "vz_m_s",
                "roll_rad",
                "pitch_rad",
                "yaw_rad",
                "rel_height_m",
                "contact_ok",
                "contact_validity"
            ]
        );
        assert_eq!(header[53], "family");
        let row = lines.next().unwrap();
        assert_eq!(
            row,
            "3,0,0,0.000000,0.000000,0.000000,0.000000,0.000000,0.000000,0.000000,0.000000,\
             0.000000,0.000000,1,0,1,0,1,0,0.8765,0.0000,1.0000,0.5000,0,0,0,0,0,0,0,0,\
             0.000,40.250,0.000,0.000,0,0,0.000000,0.000000,0.000000,0.000000,0,0,0,0,0,0,0,0,\
             0.000,-2.500,0.000,0.000,0"
        );
    }

    #[test]
    fn a_number_too_long_for_the_stack_is_written_in_shortest_form() {
        assert_eq!(written(&[(Fixed::<3>(1e70),)]), "1e70\n");
        assert_eq!(written(&[(Fixed::<3>(-0.0005),)]), "-0.001\n");
    }
}
