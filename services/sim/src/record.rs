//! Recording of a simulated run: a deterministic per-tick truth log (CSV) and the run summary the
//! orchestrator prints. Ground truth only; nothing here feeds back into control.

use crate::csv_rows::{EstimateRow, TruthRow};
use crate::row_log::RowLog;
use serde::Serialize;
use shm_types::{BodyStateV1, ContactStateV1, GaitStateV1, TerrainEstimateV1};
use sim::fall::FallCause;
use sim::stairs_score::{StairsFailure, StairsScore, TruthVerdictInput, stairs_failure};
use sim::{GroundTruth, SimTickOutput};

/// Nominal standing height of the trunk above the ground, and the band that counts as standing.
const STAND_HEIGHT_M: f64 = 0.25;
const STAND_BAND_M: f64 = 0.02;
/// Standing must last this long to count as stood up.
const STAND_HOLD_S: f64 = 0.5;

/// What a run did, from ground truth. A figure with no data (a window that never began) is
/// `None` (null in JSON), never a zero that reads like a measurement.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    pub scenario: String,
    pub seed: u64,
    pub clock: String,
    pub ticks: u64,
    pub sim_time_s: f64,
    /// World z of the trunk origin at the end.
    pub final_height_m: f64,
    /// Trunk origin above the terrain straight below it at the end.
    pub final_height_above_ground_m: f64,
    pub final_roll_rad: f64,
    pub final_pitch_rad: f64,
    pub final_yaw_rad: f64,
    pub final_x_m: f64,
    pub final_y_m: f64,
    /// Sum of the vertical ground forces on the feet, mean over the last 0.5 s.
    pub foot_force_sum_n: f64,
    pub weight_n: f64,
    /// First time the trunk was 0.25 +- 0.02 m above the ground and stayed there for 0.5 s.
    pub stand_time_s: Option<f64>,
    /// Fallen (`sim::fall`: low over the ground, tipped over, or trunk on the world) at any tick
    /// from the stand-up on. A robot that never stood has not fallen (see `stand_time_s`).
    pub fell: bool,
    /// Sim time of the first fallen tick after the stand-up.
    pub fell_at_s: Option<f64>,
    /// Which rule that tick broke (`sim::fall`): tipped_over, low_over_ground, trunk_contact.
    pub fall_cause: Option<FallCause>,
    /// Largest |roll| / |pitch| from the stand-up to the first fall (its tick included).
    pub max_abs_roll_rad: Option<f64>,
    pub max_abs_pitch_rad: Option<f64>,
    /// When the largest |roll| / |pitch| happened, where the trunk was (world x) at the largest
    /// |pitch| and whether that pitch was nose-up: which part of a flight tilts the trunk most.
    pub max_abs_roll_at_s: Option<f64>,
    pub max_abs_pitch_at_s: Option<f64>,
    pub max_abs_pitch_x_m: Option<f64>,
    pub max_abs_pitch_nose_up: Option<bool>,
    /// Mean body-frame velocities and yaw rate after `metrics_after_s`.
    pub mean_vx_m_s: Option<f64>,
    pub mean_vy_m_s: Option<f64>,
    pub mean_wz_rad_s: Option<f64>,
    /// Yaw change after `metrics_after_s` (deg), for straight-line walks.
    pub heading_drift_deg: Option<f64>,
    /// Horizontal distance travelled after `metrics_after_s`.
    pub distance_m: Option<f64>,
    /// Fastest downward trunk speed while the trunk was below 0.2 m above the ground (a hard
    /// landing shows here).
    pub max_trunk_down_speed_low_m_s: f64,
    pub metrics_after_s: f64,
    /// Lockstep ticks whose driver frames did not come within the liveness wait (a stalled
    /// chain, not a deadline: see the driver's chain-compute count for that).
    pub lockstep_timeouts: u64,
    /// Ticks whose bus traffic exceeded the 2 ms wire budget on some bus.
    pub bus_over_budget_ticks: u64,
    pub frames_rejected: u64,
    pub frames_dropped: u64,
    pub frames_corrupted: u64,
    /// Motion frames that reached a simulated motor with a non-finite value or one outside the
    /// robot's envelope (`sim::envelope`); must be 0 in every run, faults included.
    pub bad_commands_to_motors: u64,
    /// From the stand-up to the first fall (None if the robot never stood): trunk contacts with the world (events = rising edges, and ticks),
    /// thigh and shin contacts (events summed over the legs, and ticks with any).
    pub trunk_contacts: Option<u64>,
    pub trunk_contact_ticks: Option<u64>,
    pub thigh_contacts: Option<u64>,
    pub shin_contacts: Option<u64>,
    pub shin_contact_ticks: Option<u64>,
    /// The world as built for this seed: start pose, friction and, on stairs, each step's rise.
    pub world: WorldReport,
    /// Stairs only (null on other worlds; definitions in `sim::stairs_score`): edges of the
    /// flight up / down crossed by all four feet, the exit reached, the mean forward speed from
    /// the first foot on the first tread to the exit.
    pub steps_up: Option<u32>,
    pub steps_down: Option<u32>,
    pub reached_exit: Option<bool>,
    pub reached_exit_at_s: Option<f64>,
    pub mean_speed_flight_m_s: Option<f64>,
    /// Stairs only: success as far as ground truth tells (every step, exit, no fall, no trunk
    /// contact, tilt <= 0.6 rad); `stairdog sim` adds the driver's safety stops for `success`.
    pub success_from_truth: Option<bool>,
    /// Stairs only: why ground truth failed the run (`sim::stairs_score::StairsFailure`, the
    /// first of its rules broken); null for a success and on other worlds.
    pub stairs_failure: Option<StairsFailure>,
    /// Rows for which the loop waited for a log writer thread (truth.csv, estimates.csv: its
    /// channel full, the disk more than 16 s behind); 0 in a healthy run.
    pub log_waits: u64,
}

/// The drawn world of a run, reported so a result can be traced to its geometry.
#[derive(Debug, Clone, Default, Serialize)]
pub struct WorldReport {
    pub start_x_m: f64,
    pub start_y_m: f64,
    pub start_yaw_deg: f64,
    pub friction: f64,
    /// Stairs: the rise of each step going up, then the drop of each step going down (m).
    pub rise_up_m: Option<Vec<f64>>,
    pub drop_down_m: Option<Vec<f64>>,
    /// Stairs: x of the last edge of the flight (the exit floor lies beyond).
    pub exit_edge_x_m: Option<f64>,
    /// Stairs: the flight as built (`sim::stairs::StairGeometry`), for the run's side view: x of
    /// each edge up / down and the height of the tread beyond it (world frame, along +x).
    pub up_edge_x_m: Option<Vec<f64>>,
    pub up_tread_z_m: Option<Vec<f64>>,
    pub down_edge_x_m: Option<Vec<f64>>,
    pub down_tread_z_m: Option<Vec<f64>>,
}

/// Accumulates the summary and writes the truth log.
pub struct Recorder {
    s: RunSummary,
    log: Option<RowLog<TruthRow>>,
    stand_candidate_s: Option<f64>,
    force_window: std::collections::VecDeque<f64>,
    walk_samples: u64,
    sum_v: [f64; 3],
    yaw_start: Option<f64>,
    xy_start: Option<[f64; 2]>,
    prev_yaw: f64,
    yaw_unwrapped: f64,
    prev_contact: (bool, [bool; 4], [bool; 4]),
    stairs: Option<StairsScore>,
}

/// Rising edges from `prev` to `now`.
fn entries(prev: &[bool; 4], now: &[bool; 4]) -> u64 {
    prev.iter().zip(now).filter(|(p, n)| !**p && **n).count() as u64
}

impl Recorder {
    /// A recorder; `log_path` gets the per-tick CSV when given.
    pub fn new(
        scenario: &str,
        seed: u64,
        clock: &str,
        metrics_after_s: f64,
        log_path: Option<&std::path::Path>,
    ) -> csv::Result<Recorder> {
        // The header (the row struct's field names) comes with the first row.
        let log = log_path.map(RowLog::create).transpose()?;
        Ok(Recorder {
            s: RunSummary {
                scenario: scenario.into(),
                seed,
                clock: clock.into(),
                ticks: 0,
                sim_time_s: 0.0,
                final_height_m: 0.0,
                final_height_above_ground_m: 0.0,
                final_roll_rad: 0.0,
                final_pitch_rad: 0.0,
                final_yaw_rad: 0.0,
                final_x_m: 0.0,
                final_y_m: 0.0,
                foot_force_sum_n: 0.0,
                weight_n: 0.0,
                stand_time_s: None,
                fell: false,
                fell_at_s: None,
                fall_cause: None,
                max_abs_roll_rad: None,
                max_abs_pitch_rad: None,
                max_abs_roll_at_s: None,
                max_abs_pitch_at_s: None,
                max_abs_pitch_x_m: None,
                max_abs_pitch_nose_up: None,
                mean_vx_m_s: None,
                mean_vy_m_s: None,
                mean_wz_rad_s: None,
                heading_drift_deg: None,
                distance_m: None,
                max_trunk_down_speed_low_m_s: 0.0,
                metrics_after_s,
                lockstep_timeouts: 0,
                bus_over_budget_ticks: 0,
                frames_rejected: 0,
                frames_dropped: 0,
                frames_corrupted: 0,
                bad_commands_to_motors: 0,
                trunk_contacts: None,
                trunk_contact_ticks: None,
                thigh_contacts: None,
                shin_contacts: None,
                shin_contact_ticks: None,
                world: WorldReport::default(),
                steps_up: None,
                steps_down: None,
                reached_exit: None,
                reached_exit_at_s: None,
                mean_speed_flight_m_s: None,
                success_from_truth: None,
                stairs_failure: None,
                log_waits: 0,
            },
            log,
            stand_candidate_s: None,
            force_window: std::collections::VecDeque::with_capacity(256),
            walk_samples: 0,
            sum_v: [0.0; 3],
            yaw_start: None,
            xy_start: None,
            prev_yaw: 0.0,
            yaw_unwrapped: 0.0,
            prev_contact: (false, [false; 4], [false; 4]),
            stairs: None,
        })
    }

    /// Reports the drawn world; with a stair flight, also judges its steps (`sim::stairs_score`).
    pub fn with_world(mut self, world: WorldReport, stairs: Option<StairsScore>) -> Recorder {
        self.s.world = world;
        if let Some(st) = &stairs {
            let g = st.geometry();
            self.s.world.rise_up_m = Some(g.rises_up_m());
            self.s.world.drop_down_m = Some(g.drops_down_m());
            self.s.world.exit_edge_x_m = Some(g.exit_edge_x_m);
            self.s.world.up_edge_x_m = Some(g.up_edge_x_m.clone());
            self.s.world.up_tread_z_m = Some(g.up_tread_z_m.clone());
            self.s.world.down_edge_x_m = Some(g.down_edge_x_m.clone());
            self.s.world.down_tread_z_m = Some(g.down_tread_z_m.clone());
        }
        self.stairs = stairs;
        self
    }

    /// Records one tick.
    pub fn record(&mut self, out: &SimTickOutput) -> csv::Result<()> {
        let t: &GroundTruth = &out.truth;
        let s = &mut self.s;
        s.ticks = out.tick;
        s.sim_time_s = out.sim_time_s;
        s.weight_n = t.weight_n;
        let [roll, pitch, yaw] = t.rpy_rad();
        let z = t.base_pos_world_m[2];
        let h = t.height_above_ground_m();
        let fall_cause = t.fall_cause();
        s.final_height_m = z;
        s.final_height_above_ground_m = h;
        s.final_roll_rad = roll;
        s.final_pitch_rad = pitch;
        s.final_yaw_rad = yaw;
        s.final_x_m = t.base_pos_world_m[0];
        s.final_y_m = t.base_pos_world_m[1];
        for b in &out.bus_stats {
            s.frames_rejected += u64::from(b.rejected_frames);
            s.frames_dropped += u64::from(b.dropped_frames);
            s.frames_corrupted += u64::from(b.corrupted_frames);
            s.bad_commands_to_motors += u64::from(b.bad_commands);
        }
        if out.bus_stats.iter().any(|b| b.over_budget) {
            s.bus_over_budget_ticks += 1;
        }
        let fz: f64 = t.foot_force_world_n.iter().map(|f| f[2]).sum();
        // Mean foot force over the last 0.5 s (250 ticks).
        if self.force_window.len() == 250 {
            self.force_window.pop_front();
        }
        self.force_window.push_back(fz);
        s.foot_force_sum_n = self.force_window.iter().sum::<f64>() / self.force_window.len() as f64;
        // Stand detection: 0.25 +- 0.02 m above the ground continuously for 0.5 s.
        if (h - STAND_HEIGHT_M).abs() <= STAND_BAND_M {
            let since = *self.stand_candidate_s.get_or_insert(out.sim_time_s);
            if s.stand_time_s.is_none() && out.sim_time_s - since >= STAND_HOLD_S {
                s.stand_time_s = Some(since);
            }
        } else {
            self.stand_candidate_s = None;
        }
        if h < 0.2 {
            s.max_trunk_down_speed_low_m_s =
                s.max_trunk_down_speed_low_m_s.max(-t.base_v_world_m_s[2]);
        }
        // From the moment the robot has stood up until it first falls (the fall's own tick
        // included): falls, tilt and body contacts. A robot lying on the floor touches it with
        // its trunk and tilts any way at all, which says nothing about how it walked.
        if s.stand_time_s.is_some() && !s.fell {
            if fall_cause.is_some() {
                s.fell = true;
                s.fell_at_s = Some(out.sim_time_s);
                s.fall_cause = fall_cause;
            }
            if new_max(&mut s.max_abs_roll_rad, roll.abs()) {
                s.max_abs_roll_at_s = Some(out.sim_time_s);
            }
            if new_max(&mut s.max_abs_pitch_rad, pitch.abs()) {
                s.max_abs_pitch_at_s = Some(out.sim_time_s);
                s.max_abs_pitch_x_m = Some(t.base_pos_world_m[0]);
                // ZYX pitch: positive turns +x (the nose) down.
                s.max_abs_pitch_nose_up = Some(pitch < 0.0);
            }
            let (p_trunk, p_thigh, p_shin) = self.prev_contact;
            let add = |c: &mut Option<u64>, n: u64| *c = Some(c.unwrap_or(0) + n);
            add(
                &mut s.trunk_contacts,
                u64::from(t.trunk_contact && !p_trunk),
            );
            add(&mut s.trunk_contact_ticks, u64::from(t.trunk_contact));
            add(&mut s.thigh_contacts, entries(&p_thigh, &t.thigh_contact));
            add(&mut s.shin_contacts, entries(&p_shin, &t.shin_contact));
            add(
                &mut s.shin_contact_ticks,
                u64::from(t.shin_contact.iter().any(|&c| c)),
            );
        }
        self.prev_contact = (t.trunk_contact, t.thigh_contact, t.shin_contact);
        // Steps and the exit count only until the first fall (stairs_score.rs).
        if let Some(st) = self.stairs.as_mut().filter(|_| !s.fell) {
            st.record(out.sim_time_s, t);
        }
        if out.sim_time_s >= s.metrics_after_s {
            let (c, sn) = (yaw.cos(), yaw.sin());
            let v = t.base_v_world_m_s;
            self.sum_v[0] += c * v[0] + sn * v[1];
            self.sum_v[1] += -sn * v[0] + c * v[1];
            self.sum_v[2] += t.base_omega_body_rad_s[2];
            self.walk_samples += 1;
            let n = self.walk_samples as f64;
            s.mean_vx_m_s = Some(self.sum_v[0] / n);
            s.mean_vy_m_s = Some(self.sum_v[1] / n);
            s.mean_wz_rad_s = Some(self.sum_v[2] / n);
            match self.yaw_start {
                None => {
                    self.yaw_start = Some(yaw);
                    self.prev_yaw = yaw;
                    self.yaw_unwrapped = yaw;
                    self.xy_start = Some([t.base_pos_world_m[0], t.base_pos_world_m[1]]);
                    s.heading_drift_deg = Some(0.0);
                }
                Some(y0) => {
                    let mut d = yaw - self.prev_yaw;
                    d = (d + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
                        - std::f64::consts::PI;
                    self.yaw_unwrapped += d;
                    self.prev_yaw = yaw;
                    s.heading_drift_deg = Some((self.yaw_unwrapped - y0).to_degrees());
                }
            }
            if let Some([x0, y0]) = self.xy_start {
                s.distance_m = Some((t.base_pos_world_m[0] - x0).hypot(t.base_pos_world_m[1] - y0));
            }
        }
        if let Some(w) = &mut self.log {
            w.push(TruthRow::new(out))?;
        }
        Ok(())
    }

    /// Sets the lockstep miss count.
    pub fn set_lockstep_timeouts(&mut self, n: u64) {
        self.s.lockstep_timeouts = n;
    }

    /// Writes the rest of the log and returns the summary.
    pub fn finish(mut self) -> csv::Result<RunSummary> {
        if let Some(w) = self.log.take() {
            self.s.log_waits = w.finish()?;
        }
        self.judge_stairs();
        Ok(self.s)
    }

    /// Fills the stairs figures from the step bookkeeping and the rest of the summary.
    fn judge_stairs(&mut self) {
        let Some(st) = &self.stairs else { return };
        let s = &mut self.s;
        s.steps_up = Some(st.steps_up());
        s.steps_down = Some(st.steps_down());
        s.reached_exit_at_s = st.reached_exit_at_s();
        s.reached_exit = Some(s.reached_exit_at_s.is_some());
        s.mean_speed_flight_m_s = st.mean_speed_flight_m_s();
        s.stairs_failure = stairs_failure(&TruthVerdictInput {
            all_steps_crossed: st.all_steps_crossed(),
            climbed_all_up: st.climbed_all_up(),
            reached_exit: s.reached_exit_at_s.is_some(),
            fell: s.fell,
            trunk_contacts: s.trunk_contacts,
            max_abs_roll_rad: s.max_abs_roll_rad,
            max_abs_pitch_rad: s.max_abs_pitch_rad,
        });
        s.success_from_truth = Some(s.stairs_failure.is_none());
    }
}

/// Raises the running maximum `m` to `x` (a NaN never raises it; the first value starts it, at
/// 0 if NaN); true when `x` became the new maximum or started it.
fn new_max(m: &mut Option<f64>, x: f64) -> bool {
    match m {
        Some(v) if x <= *v || x.is_nan() => false,
        _ => {
            *m = Some(if x.is_nan() { 0.0 } else { x });
            true
        }
    }
}

/// The controllers' estimates of one tick, as the sim read them (None = not published for it).
#[derive(Debug, Clone, Copy, Default)]
pub struct TickEstimates {
    pub body: Option<BodyStateV1>,
    pub contact: Option<ContactStateV1>,
    pub terrain: Option<TerrainEstimateV1>,
    pub gait: Option<GaitStateV1>,
}

/// Writes `estimates.csv`: one row per tick with what the estimators published for that tick,
/// to be joined with `truth.csv` on `tick` by `stairdog validate-estimation`. Observation only.
pub struct EstimateRecorder {
    w: RowLog<EstimateRow>,
}

impl EstimateRecorder {
    /// Creates the file; the header (the row struct's field names) comes with the first row.
    pub fn new(path: &std::path::Path) -> csv::Result<EstimateRecorder> {
        Ok(EstimateRecorder {
            w: RowLog::create(path)?,
        })
    }

    /// Appends the row of `tick`; missing messages are written as zeros with their `_ok` flag 0.
    pub fn record(&mut self, tick: u64, e: &TickEstimates) -> csv::Result<()> {
        self.w.push(EstimateRow::new(
            tick,
            e.body.as_ref(),
            e.contact.as_ref(),
            e.terrain.as_ref(),
            e.gait.as_ref(),
        ))
    }

    /// Writes the rest of the file; returns the loop's waits for the writer.
    pub fn finish(self) -> csv::Result<u64> {
        self.w.finish()
    }
}

#[cfg(test)]
#[path = "record_tests.rs"]
mod tests;
