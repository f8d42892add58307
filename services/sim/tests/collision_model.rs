//! The generated model's collision shapes, rotors, mass and inertia against Xiaomi's public
//! description (`MiRoboticsLab/cyberdog_simulator` `cyberdog_description/xacro/*.xacro` and
//! `meshes/knee.dae`, `cyberdog_locomotion` `common/config/cyberdog2-description.yaml`; see the
//! constants in `sim::mjcf`), read back from MuJoCo's compiled model, not from the MJCF text.
#![allow(clippy::expect_used, clippy::unwrap_used)] // tests may panic on setup failure

mod common;

use common::{config, stand_pose};
use mujoco_rs::prelude::*;
use nalgebra::{Matrix3, Vector3};
use robot::{Leg, RobotParams};
use sim::SimCore;
use sim::mjcf::{self, LEG_NAMES, TRUNK_BODY};

/// The description's numbers, written out here (not taken from `sim::mjcf`) so the test checks
/// the constants rather than repeating them.
/// const.xacro `body_length`, `body_width`, `body_height`.
const DESC_TRUNK_SIZE_M: [f64; 3] = [0.236, 0.190, 0.109];
/// robot.xacro: the body box is centred on the body origin, so its bottom is at -height / 2.
const DESC_TRUNK_BOTTOM_Z_M: f64 = -0.0545;
/// const.xacro `abad_radius` / `hip_shoulder_radius`.
const DESC_HIP_CYLINDER_RADIUS_M: f64 = 0.039;
/// leg.xacro `${name}_knee_rubber`: sphere radius 0.016 at x = -knee_rubber / 2 = -0.010.
const DESC_KNEE_SPHERE_RADIUS_M: f64 = 0.016;
const DESC_KNEE_BEHIND_M: f64 = 0.026;
/// knee.dae / issue 13: the lower shin's front face is 18-21 mm ahead of the knee-foot line.
const DESC_SHIN_FRONT_M: [f64; 2] = [0.018, 0.021];
/// leg.xacro rotor joints: abad rotor `abad_rotor_offset` inboard of the abad joint; hip and knee
/// rotors at `hip_offset + hip_rotor_offset` and `hip_offset + knee_rotor_offset` out along the
/// abad link.
const DESC_ABAD_ROTOR_INBOARD_M: f64 = 0.0642303;
const DESC_HIP_ROTOR_OUT_M: f64 = 0.094 - 0.07577;
const DESC_KNEE_ROTOR_OUT_M: f64 = 0.094 - 0.0342303;

fn model() -> (RobotParams, MjModel) {
    let cfg = config("flat");
    let robot = cfg.robot;
    let core = SimCore::new(cfg).expect("sim core");
    let model = MjModel::from_xml_string(core.mjcf()).expect("model compiles");
    (robot, model)
}

fn body(m: &MjModel, name: &str) -> usize {
    m.name_to_id(MjtObjBase::mjOBJ_BODY, name)
        .unwrap_or_else(|| panic!("no body {name}"))
}

fn geom_name(m: &MjModel, g: usize) -> String {
    m.id_to_name(MjtObjBase::mjOBJ_GEOM, g)
        .unwrap_or("?")
        .to_owned()
}

/// Geoms hanging on body `b`.
fn geoms_on(m: &MjModel, b: usize) -> Vec<usize> {
    (0..m.geom_bodyid().len())
        .filter(|&g| m.geom_bodyid()[g] as usize == b)
        .collect()
}

/// Rotation of a geom in its body frame.
fn rot(q: [f64; 4]) -> Matrix3<f64> {
    let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        q[0], q[1], q[2], q[3],
    ));
    *q.to_rotation_matrix().matrix()
}

/// A capsule or cylinder's axis end points (body frame) and radius.
fn segment(m: &MjModel, g: usize) -> (Vector3<f64>, Vector3<f64>, f64) {
    let c = Vector3::from(m.geom_pos()[g]);
    let axis = rot(m.geom_quat()[g]) * Vector3::z();
    let [r, half, _] = m.geom_size()[g];
    (c - half * axis, c + half * axis, r)
}

fn v_close(a: Vector3<f64>, b: [f64; 3], tol: f64) -> bool {
    (a - Vector3::from(b)).amax() <= tol
}

#[test]
fn robot_geoms_never_collide_with_each_other() {
    let (_, m) = model();
    for g in 0..m.geom_bodyid().len() {
        if m.geom_bodyid()[g] == 0 {
            continue;
        }
        assert_eq!(m.geom_contype()[g], 1, "{} collides", geom_name(&m, g));
        assert_eq!(
            m.geom_conaffinity()[g],
            0,
            "{} would collide with other robot geoms",
            geom_name(&m, g)
        );
    }
}

#[test]
fn trunk_box_and_head_boxes_are_the_descriptions() {
    let (_, m) = model();
    let trunk = body(&m, TRUNK_BODY);
    let geoms = geoms_on(&m, trunk);
    let boxes: Vec<usize> = geoms
        .iter()
        .copied()
        .filter(|&g| m.geom_type()[g] == MjtGeomBase::mjGEOM_BOX)
        .collect();
    assert_eq!(boxes.len(), geoms.len(), "only boxes on the trunk");
    // The largest box is the trunk's.
    let main = *boxes
        .iter()
        .max_by(|&&a, &&b| m.geom_size()[a][0].total_cmp(&m.geom_size()[b][0]))
        .expect("a trunk box");
    let full = m.geom_size()[main].map(|h| 2.0 * h);
    eprintln!(
        "trunk box {full:?} at {:?} (description {DESC_TRUNK_SIZE_M:?})",
        m.geom_pos()[main]
    );
    for k in 0..3 {
        assert!(
            (full[k] - DESC_TRUNK_SIZE_M[k]).abs() < 1e-9,
            "trunk box size {full:?} vs {DESC_TRUNK_SIZE_M:?}"
        );
    }
    // Lowest point of everything on the trunk body, in the trunk frame.
    let lowest = geoms
        .iter()
        .map(|&g| {
            let r = rot(m.geom_quat()[g]);
            let s = m.geom_size()[g];
            m.geom_pos()[g][2] - (0..3).map(|k| r[(2, k)].abs() * s[k]).sum::<f64>()
        })
        .fold(f64::INFINITY, f64::min);
    eprintln!("trunk lowest point z {lowest:.4} m (description {DESC_TRUNK_BOTTOM_Z_M})");
    assert!(
        (lowest - DESC_TRUNK_BOTTOM_Z_M).abs() <= 1e-3,
        "trunk bottom at {lowest} m"
    );
    // robot.xacro link `head`: two boxes.
    let head = [
        ([0.256, 0.0, 0.120], [0.076, 0.060, 0.040]),
        ([0.225, 0.0, 0.150], [0.020, 0.080, 0.100]),
    ];
    for (pos, size) in head {
        let found = boxes.iter().any(|&g| {
            v_close(Vector3::from(m.geom_pos()[g]), pos, 1e-9)
                && v_close(Vector3::from(m.geom_size()[g].map(|h| 2.0 * h)), size, 1e-9)
        });
        assert!(found, "no head box {size:?} at {pos:?}");
    }
}

#[test]
fn hip_cylinders_hang_on_the_abad_links() {
    let (_, m) = model();
    for leg in Leg::ALL {
        let i = leg.index();
        let s = leg.side_sign();
        let abad = body(&m, &mjcf::link_body_name(i, "abad"));
        let cyl: Vec<usize> = geoms_on(&m, abad)
            .into_iter()
            .filter(|&g| m.geom_type()[g] == MjtGeomBase::mjGEOM_CYLINDER)
            .collect();
        assert_eq!(
            cyl.len(),
            2,
            "{}: abad and hip-shoulder cylinders",
            LEG_NAMES[i]
        );
        let mut centres_y: Vec<f64> = Vec::new();
        for g in cyl {
            let (a, b, r) = segment(&m, g);
            assert!(
                (r - DESC_HIP_CYLINDER_RADIUS_M).abs() < 1e-12,
                "hip cylinder radius {r}"
            );
            assert!((b - a).normalize().y.abs() > 1.0 - 1e-9, "axis along y");
            assert!(((b - a).norm() - 0.035).abs() < 1e-9, "length 0.035 m");
            let c = 0.5 * (a + b);
            assert!(c.x.abs() < 1e-12 && c.z.abs() < 1e-12, "on the abad axis");
            centres_y.push(s * c.y);
        }
        centres_y.sort_by(f64::total_cmp);
        // At the abad joint and at hip_offset - hip_shoulder_length out.
        assert!(centres_y[0].abs() < 1e-9 && (centres_y[1] - 0.059).abs() < 1e-9);
    }
}

/// Largest distance ahead (+x, perpendicular to the knee-foot line in the x-z plane) that the
/// shank's capsules reach, at depths along the line from `d0` to `d1` below the knee.
fn shin_front_m(m: &MjModel, shank: usize, foot: Vector3<f64>, d0: f64, d1: f64) -> f64 {
    let u = foot.normalize();
    let n = Vector3::new(-u.z, 0.0, u.x);
    let n = if n.x < 0.0 { -n } else { n };
    let mut front = f64::NEG_INFINITY;
    for g in geoms_on(m, shank) {
        if m.geom_type()[g] != MjtGeomBase::mjGEOM_CAPSULE {
            continue;
        }
        let (a, b, r) = segment(m, g);
        assert!(a.y.abs() < 1e-12 && b.y.abs() < 1e-12);
        for k in 0..=200 {
            let d = d0 + (d1 - d0) * f64::from(k) / 200.0;
            for j in 0..=400 {
                let p = a + (b - a) * (f64::from(j) / 400.0);
                let dz = p.dot(&u) - d;
                if dz.abs() <= r {
                    front = front.max(p.dot(&n) + (r * r - dz * dz).sqrt());
                }
            }
        }
    }
    front
}

#[test]
fn shin_reaches_the_forward_bow_and_knee_sphere_the_rubber() {
    let (p, m) = model();
    for leg in Leg::ALL {
        let i = leg.index();
        let name = LEG_NAMES[i];
        let shank = body(&m, &mjcf::link_body_name(i, "shank"));
        let site = m
            .name_to_id(MjtObjBase::mjOBJ_SITE, &mjcf::foot_site_name(i))
            .expect("foot site");
        assert_eq!(m.site_bodyid()[site] as usize, shank);
        let foot = Vector3::from(m.site_pos()[site]);
        let l3 = foot.norm();
        // The lower shin: from half way down to the top of the foot sphere.
        let lower = shin_front_m(&m, shank, foot, 0.5 * l3, l3 - p.geometry.foot_radius_m);
        let upper = shin_front_m(&m, shank, foot, 0.03, 0.5 * l3);
        eprintln!(
            "{name}: shin front ahead of the knee-foot line: lower shin max {:.1} mm, upper {:.1} mm",
            1e3 * lower,
            1e3 * upper
        );
        assert!(
            (DESC_SHIN_FRONT_M[0]..=DESC_SHIN_FRONT_M[1]).contains(&lower),
            "{name}: lower shin front {lower} m ahead of the knee-foot line"
        );
        assert!(upper < lower, "the bow is in the lower shin");

        // Knee rubber: a sphere on the shank; nothing on the shank reaches further behind.
        let foot_geom = m
            .name_to_id(MjtObjBase::mjOBJ_GEOM, &mjcf::foot_geom_name(i))
            .expect("foot geom");
        let mut behind = f64::NEG_INFINITY;
        let mut knee_sphere = None;
        for g in geoms_on(&m, shank) {
            if g == foot_geom {
                continue;
            }
            let reach = match m.geom_type()[g] {
                MjtGeomBase::mjGEOM_SPHERE => {
                    knee_sphere = Some(m.geom_size()[g][0]);
                    -m.geom_pos()[g][0] + m.geom_size()[g][0]
                }
                MjtGeomBase::mjGEOM_CAPSULE => {
                    let (a, b, r) = segment(&m, g);
                    (-a.x).max(-b.x) + r
                }
                t => panic!("unexpected shank geom type {t:?}"),
            };
            behind = behind.max(reach);
        }
        let r = knee_sphere.expect("a knee sphere");
        assert!(
            (r - DESC_KNEE_SPHERE_RADIUS_M).abs() < 1e-12,
            "knee sphere radius {r}"
        );
        eprintln!(
            "{name}: shank reaches {:.1} mm behind the knee",
            1e3 * behind
        );
        assert!(
            (behind - DESC_KNEE_BEHIND_M).abs() < 1e-9,
            "{name}: knee reaches {behind} m behind"
        );
    }
}

#[test]
fn rotors_sit_where_the_description_puts_them() {
    let (_, m) = model();
    let mut d = MjData::new(&m);
    d.forward(); // q = 0, trunk at the origin frame's orientation
    let xpos = |name: &str| Vector3::from(d.xpos()[body(&m, name)]);
    for leg in Leg::ALL {
        let i = leg.index();
        let n = LEG_NAMES[i];
        let (s, fs) = (leg.side_sign(), leg.front_sign());
        let abad = xpos(&mjcf::link_body_name(i, "abad"));
        let rel = |rotor: &str| xpos(&format!("{n}_{rotor}_rotor")) - abad;
        let tol = 1e-9;
        assert!(
            v_close(
                rel("abad"),
                [-fs * DESC_ABAD_ROTOR_INBOARD_M, 0.0, 0.0],
                tol
            ),
            "{n} abad rotor at {:?}",
            rel("abad")
        );
        assert!(
            v_close(rel("hip"), [0.0, s * DESC_HIP_ROTOR_OUT_M, 0.0], tol),
            "{n} hip rotor at {:?}",
            rel("hip")
        );
        assert!(
            v_close(rel("knee"), [0.0, s * DESC_KNEE_ROTOR_OUT_M, 0.0], tol),
            "{n} knee rotor at {:?}",
            rel("knee")
        );
    }
}

/// Whole-body mass, CoM and inertia about the CoM (trunk frame) with the trunk at identity and
/// joint angles `q`.
fn whole_body(m: &MjModel, q: &[f64; 12]) -> (f64, Vector3<f64>, Matrix3<f64>) {
    let mut d = MjData::new(m);
    d.qpos_mut()[7..19].copy_from_slice(q);
    d.forward();
    let masses = m.body_mass();
    let total: f64 = masses.iter().sum();
    let com = (1..masses.len())
        .map(|b| masses[b] * Vector3::from(d.xipos()[b]))
        .sum::<Vector3<f64>>()
        / total;
    let mut inertia = Matrix3::zeros();
    for (b, &mass) in masses.iter().enumerate().skip(1) {
        let r = Matrix3::from_row_slice(&d.ximat()[b]);
        let local = Matrix3::from_diagonal(&Vector3::from(m.body_inertia()[b]));
        let x = Vector3::from(d.xipos()[b]) - com;
        inertia += r * local * r.transpose()
            + mass * (Matrix3::identity() * x.norm_squared() - x * x.transpose());
    }
    (total, com, inertia)
}

/// The same with the legs straight (q = 0, every link frame aligned with the trunk), computed
/// from `RobotParams` and the description's rotor locations alone: the mass exact, the inertia
/// to rounding.
fn expected_straight(p: &RobotParams) -> (f64, Vector3<f64>, Matrix3<f64>) {
    let d = p.rotor.inertia_diag_kg_m2; // spin axis z
    let spin_x = Matrix3::from_diagonal(&Vector3::new(d[2], d[0], d[1]));
    let spin_y = Matrix3::from_diagonal(&Vector3::new(d[0], d[2], d[1]));
    // (mass, CoM, inertia about the CoM), all in the trunk frame.
    let mut parts: Vec<(f64, Vector3<f64>, Matrix3<f64>)> = vec![(
        p.trunk.mass_kg,
        Vector3::from(p.trunk.com_m),
        p.trunk.inertia_matrix_kg_m2(),
    )];
    let g = &p.geometry;
    for leg in Leg::ALL {
        let (s, fs) = (leg.side_sign(), leg.front_sign());
        let abad = Vector3::new(fs * g.hip_offset_x_m, s * g.hip_offset_y_m, 0.0);
        let thigh = abad + Vector3::new(0.0, s * g.abad_link_m, 0.0);
        let shank = thigh + Vector3::new(0.0, 0.0, -g.thigh_m);
        for (origin, b) in [abad, thigh, shank].into_iter().zip(p.leg_links(leg)) {
            parts.push((
                b.mass_kg,
                origin + Vector3::from(b.com_m),
                b.inertia_matrix_kg_m2(),
            ));
        }
        let r = p.rotor.mass_kg;
        parts.push((
            r,
            abad + Vector3::new(-fs * DESC_ABAD_ROTOR_INBOARD_M, 0.0, 0.0),
            spin_x,
        ));
        for out in [DESC_HIP_ROTOR_OUT_M, DESC_KNEE_ROTOR_OUT_M] {
            parts.push((r, abad + Vector3::new(0.0, s * out, 0.0), spin_y));
        }
    }
    let total: f64 = parts.iter().map(|x| x.0).sum();
    let com = parts.iter().map(|x| x.0 * x.1).sum::<Vector3<f64>>() / total;
    let inertia = parts
        .iter()
        .map(|(m, c, i)| {
            let x = c - com;
            i + *m * (Matrix3::identity() * x.norm_squared() - x * x.transpose())
        })
        .sum();
    (total, com, inertia)
}

#[test]
fn whole_body_mass_and_inertia() {
    let (p, m) = model();
    let (mass, com, straight) = whole_body(&m, &[0.0; 12]);
    assert!(
        (mass - p.total_mass_kg()).abs() <= 1e-12 * mass,
        "{mass} vs {}",
        p.total_mass_kg()
    );
    let (want_mass, want_com, want) = expected_straight(&p);
    assert!((mass - want_mass).abs() <= 1e-12 * mass);
    // MuJoCo's frame is the trunk's at qpos0 (0.3 m up); compare the CoM relative to it.
    let com_trunk = com - Vector3::new(0.0, 0.0, 0.3);
    assert!(
        (com_trunk - want_com).amax() < 1e-9,
        "CoM {com_trunk:?} vs {want_com:?}"
    );
    let rel = (straight - want).amax() / want.amax();
    assert!(
        rel < 1e-6,
        "whole-body inertia {straight:?} vs description {want:?}"
    );
    let (_, com_stand, stand) = whole_body(&m, &stand_pose(&p, p.stance.nominal_height_m));
    let diag = |i: &Matrix3<f64>| [i[(0, 0)], i[(1, 1)], i[(2, 2)]];
    eprintln!(
        "mass {mass:.4} kg; legs straight: CoM {:.4?} inertia diag {:.5?}; standing at {} m: CoM {:.4?} inertia diag {:.5?}; mpc lumped {:?}",
        com_trunk.as_slice(),
        diag(&straight),
        p.stance.nominal_height_m,
        (com_stand - Vector3::new(0.0, 0.0, 0.3)).as_slice(),
        diag(&stand),
        p.mpc.inertia_diag_kg_m2
    );
}

#[test]
fn a_hip_cylinder_on_a_stair_is_a_trunk_contact() {
    // Trunk level, its origin 0.15 m before the first riser and 0.03 m over the tread: only the
    // front hip cylinders (x 0.125..0.203 m ahead of the origin, 0.039 m below it) reach into the
    // step; the trunk box ends 0.118 m ahead and the head boxes are 0.08 m above the origin.
    let mut c = common::core("stairs");
    let (pos, size) = {
        let m = c.mj_data().model();
        let g = m
            .name_to_id(MjtObjBase::mjOBJ_GEOM, "stair_up_0")
            .expect("first step");
        (m.geom_pos()[g], m.geom_size()[g])
    };
    let (riser_x, tread_z) = (pos[0] - size[0], pos[2] + size[2]);
    // Thighs swung up and back (hip -2.3, knee 2.5): the front feet hang 0.055 m behind the
    // hip and 0.09 m below it, clear of the riser and the floor.
    let q = [0.0, -2.3, 2.5].repeat(4);
    c.set_pose(
        [riser_x - 0.15, 0.0, tread_z + 0.03],
        &q.try_into().expect("12 angles"),
    );
    let mut out = sim::SimTickOutput::default();
    c.step([&[], &[], &[], &[]], &mut out);
    let t = &out.truth;
    assert!(t.trunk_contact, "hip cylinder in the step: a trunk contact");
    assert!(!t.foot_contact.iter().any(|&f| f));
    let d = c.mj_data();
    let m = d.model();
    let robot_geoms: Vec<String> = d
        .contact()
        .iter()
        .flat_map(|k| [k.geom1, k.geom2])
        .filter(|&g| m.geom_bodyid()[g as usize] != 0)
        .map(|g| geom_name(m, g as usize))
        .collect();
    assert!(
        !robot_geoms.is_empty() && robot_geoms.iter().all(|n| n.contains("hip_cylinder")),
        "only hip cylinders touch: {robot_geoms:?}"
    );
}
