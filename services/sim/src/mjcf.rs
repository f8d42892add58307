//! MJCF generation: the CyberDog 2 model from `robot::RobotParams` plus the scenario's world.
//!
//! Kinematic chain per leg (derived so MuJoCo's foot equals SPEC.md 3's MIT formula):
//! abad body at the hip offset, hinge about +x; thigh body offset `side * abad_link` along y,
//! hinge about -y; shank body at -thigh along z, hinge about -y; foot centre at -shank along z.
//! With R_x(q1) R_y(-q2) [(0, s l1, 0) + (0,0,-l2) + R_y(-q3)(0,0,-l3)] this gives exactly
//! p_x = l3 s23 + l2 s2, p_y = l1 s c1 + s1 (l3 c23 + l2 c2), p_z = l1 s s1 - c1 (l3 c23 + l2 c2).

use std::fmt::Write;

use robot::{Leg, RigidBodyParams, RobotParams};

use crate::config::{Scenario, Terrain};

/// Names of generated objects, shared with the core for id lookups.
pub const TRUNK_BODY: &str = "trunk";
pub const IMU_SITE: &str = "imu";
pub const LEG_NAMES: [&str; 4] = ["FR", "FL", "RR", "RL"];
pub const JOINT_SUFFIX: [&str; 3] = ["abad", "hip", "knee"];

/// Sensor order in `sensordata`: framequat (4), gyro (3), accelerometer (3).
pub const SENSOR_QUAT_ADR: usize = 0;
pub const SENSOR_GYRO_ADR: usize = 4;
pub const SENSOR_ACCEL_ADR: usize = 7;
pub const SENSOR_DATA_LEN: usize = 10;
/// Geom group of every terrain geom (robot geoms stay in group 0): ray casts for the ground
/// under the trunk see only the world.
pub const TERRAIN_GEOM_GROUP: usize = 3;

/// Collision shapes. Sizes and positions are Xiaomi's public description,
/// `MiRoboticsLab/cyberdog_simulator` `cyberdog_robot/cyberdog_description/xacro/{const,leg,robot}.xacro`
/// (cited per constant as const.xacro / leg.xacro / robot.xacro), in the link frames of that
/// description, which at zero joint angles are aligned with the trunk frame like ours.
///
/// Trunk collision box, full lengths x y z: const.xacro `body_length`, `body_width`,
/// `body_height`.
pub const TRUNK_BOX_SIZE_M: [f64; 3] = [0.236, 0.190, 0.109];
/// Trunk box centre in the trunk frame: robot.xacro link `body` collision origin `0 0 0`, so the
/// belly is `body_height / 2` = 0.0545 m below the hip axes. Lying with the motors off, the
/// folded legs give way until the belly and the four knee rubbers carry the robot (the abads
/// splay by about 0.36 rad; the old belly, 9 cm down, rested on the feet).
pub const TRUNK_BOX_POS_M: [f64; 3] = [0.0, 0.0, 0.0];
/// Head collision boxes on the trunk, `(centre, full size)`: robot.xacro link `head` (fixed to
/// `body` at the origin), the snout box `0.076 0.060 0.040` at `0.256 0 0.120` and the box behind
/// it `0.020 0.080 0.100` at `0.225 0 0.150`.
pub const HEAD_BOXES_M: [([f64; 3], [f64; 3]); 2] = [
    ([0.256, 0.0, 0.120], [0.076, 0.060, 0.040]),
    ([0.225, 0.0, 0.150], [0.020, 0.080, 0.100]),
];
/// Radius of the hip cylinders (the abad and hip motor housings): const.xacro `abad_radius` and
/// `hip_shoulder_radius`.
pub const HIP_CYLINDER_RADIUS_M: f64 = 0.039;
/// Length of each hip cylinder along y: const.xacro `abad_length` and `hip_shoulder_length`.
pub const HIP_CYLINDER_LENGTH_M: f64 = 0.035;
/// The two hip cylinders on each abad link, centred on its x axis at these distances out from
/// the abad joint (times the side sign): leg.xacro puts the `abad` link's cylinder at the joint
/// (origin `0 0 0`, rpy `pi/2 0 0` = axis along y) and fixes `hip_shoulder` to the abad link at
/// `hip_offset - hip_shoulder_length` = 0.094 - 0.035.
pub const HIP_CYLINDER_OFFSETS_Y_M: [f64; 2] = [0.0, 0.094 - 0.035];
/// Knee rubber sphere radius: leg.xacro `${name}_knee_rubber` collision, `sphere radius="0.016"`.
pub const KNEE_SPHERE_RADIUS_M: f64 = 0.016;
/// Knee rubber centre in the shank (knee link) frame: leg.xacro origin
/// `${-knee_rubber/2.0} 0 -0.007` with const.xacro `knee_rubber` = 0.02. It reaches
/// 0.010 + 0.016 = 0.026 m behind the knee axis.
pub const KNEE_SPHERE_POS_M: [f64; 3] = [-0.010, 0.0, -0.007];
/// Thigh capsule radius (unchanged approximation of the thigh shell; leg.xacro's hip link box is
/// `hip_height` 0.034 deep in x and `hip_width` 0.025 wide in y).
const THIGH_CAPSULE_RADIUS_M: f64 = 0.018;
/// Radius of the two shin capsules: the shin of `meshes/knee.dae` is 18 mm wide in y (y within
/// +-9.0 mm from 0 to 135 mm below the knee) and 18.5-20.5 mm deep in x.
pub const SHIN_CAPSULE_RADIUS_M: f64 = 0.009;
/// The shin as two capsules (segment end points in the shank frame, x forward, z along the
/// knee-foot line): knee -> bend -> ankle. The real lower shin bows forward. Derived from
/// `cyberdog_description/meshes/knee.dae` (its node matrix: scale 0.001 and a 25 deg pitch) by
/// cutting the triangle mesh every 5 mm along the knee link's z and measuring the front face
/// ahead of the line from the knee to the description's foot centre (leg.xacro `foot_fixed`
/// `0.0055 0 -0.17391`; ours lies on the z axis, so "ahead of that line" is our x): 3 mm at
/// 30 mm below the knee, 8.5 mm at 60, 12.9 at 80, 17.0 at 100, 18.8 at 110, 20.2 at 120,
/// 21.5 at 130, 22.1-22.7 from 135 to 155 (just above the foot sphere). The upper capsule's
/// front follows that within 1.4 mm (3.1 / 8.5 / 12.0 / 15.6 / 17.4 / 19.2 / 20.8 mm); the lower
/// one holds the front 20.8 mm ahead from 130 mm down to 155 mm, where the foot sphere takes
/// over (up to 1.9 mm short of the mesh there, inside the 18-21 mm bow of issue 13). The old
/// single 12 mm capsule on the line reached 12 mm. The back face of the capsules stays within
/// the mesh's (the shin's back is 2-6 mm ahead of the line below 100 mm); the knee lobe behind
/// the axis is the knee sphere's.
pub const SHIN_CAPSULE_POINTS_M: [[f64; 2]; 3] =
    [[-0.006, -0.030], [0.0118, -0.130], [0.0118, -0.155]];
// Rotor locations: `robot.rotor` (`abad_rotor_inboard_m`, `hip_rotor_out_m`,
// `knee_rotor_out_m`), shared with the controllers' leg model.
/// Terrain boxes are solid from this height (the floor) up to their tread.
const STEP_FLOOR_Z_M: f64 = 0.0;
/// Length of the upper floor after a ramp, or after a flight that does not come back down:
/// long enough for any run (12 m at 0.5 m/s for 24 s), so a long walk does not step off the
/// end of the world and read as a fall; `Terrain::ground_height_m` has it endless too.
const UPPER_FLOOR_M: f64 = 40.0;

pub fn foot_geom_name(leg: usize) -> String {
    format!("{}_foot", LEG_NAMES[leg])
}

/// Body of a leg link: `link` is "abad", "thigh" or "shank".
pub fn link_body_name(leg: usize, link: &str) -> String {
    format!("{}_{link}", LEG_NAMES[leg])
}

pub fn foot_site_name(leg: usize) -> String {
    format!("{}_foot_site", LEG_NAMES[leg])
}

pub fn joint_name(leg: usize, j: usize) -> String {
    format!("{}_{}", LEG_NAMES[leg], JOINT_SUFFIX[j])
}

/// Exact text for an f64 (Rust's shortest round-trip form; MuJoCo parses it back bit-exactly).
fn v3(v: [f64; 3]) -> String {
    format!("{} {} {}", v[0], v[1], v[2])
}

/// `<inertial>` from a rigid body; the params store inertia as xx xy xz yy yz zz, MuJoCo's
/// fullinertia wants xx yy zz xy xz yz.
fn inertial(b: &RigidBodyParams) -> String {
    let i = b.inertia_kg_m2;
    format!(
        r#"<inertial pos="{}" mass="{}" fullinertia="{} {} {} {} {} {}"/>"#,
        v3(b.com_m),
        b.mass_kg,
        i[0],
        i[3],
        i[5],
        i[1],
        i[2],
        i[4]
    )
}

/// A rotor as a welded point body: its own mass and inertia (the reflected spin inertia is the
/// joint armature). `spin_axis` 0 = x, 1 = y.
fn rotor_body(name: &str, pos: [f64; 3], p: &RobotParams, spin_axis: usize) -> String {
    let d = p.rotor.inertia_diag_kg_m2;
    let diag = if spin_axis == 0 {
        [d[2], d[0], d[1]]
    } else {
        [d[0], d[2], d[1]]
    };
    format!(
        r#"<body name="{name}" pos="{}"><inertial pos="0 0 0" mass="{}" diaginertia="{}"/></body>"#,
        v3(pos),
        p.rotor.mass_kg,
        v3(diag)
    )
}

fn terrain_box(out: &mut String, name: &str, x0: f64, x1: f64, top_z: f64, width: f64) {
    let half = [0.5 * (x1 - x0), 0.5 * width, 0.5 * (top_z - STEP_FLOOR_Z_M)];
    let centre = [0.5 * (x0 + x1), 0.0, STEP_FLOOR_Z_M + half[2]];
    let _ = writeln!(
        out,
        r#"    <geom name="{name}" class="terrain" type="box" pos="{}" size="{}"/>"#,
        v3(centre),
        v3(half)
    );
}

fn world_geoms(scenario: &Scenario) -> String {
    let mut out = String::new();
    out.push_str(
        r#"    <geom name="floor" class="terrain" type="plane" size="0 0 0.05"/>
"#,
    );
    match &scenario.terrain {
        Terrain::Flat => {}
        Terrain::Stairs {
            start_x_m,
            run_m,
            width_m,
            landing_m,
            down,
            ..
        } => {
            // The same seeded geometry the run summary judges the steps against.
            let g = scenario
                .terrain
                .stair_geometry(scenario.seed)
                .unwrap_or_else(|| unreachable!("stairs terrain"));
            let up = &g.up_tread_z_m;
            let mut x = *start_x_m;
            for (i, h) in up.iter().enumerate() {
                terrain_box(
                    &mut out,
                    &format!("stair_up_{i}"),
                    x,
                    x + run_m,
                    *h,
                    *width_m,
                );
                x += run_m;
            }
            let top = up.last().copied().unwrap_or(0.0);
            let landing = if *down {
                *landing_m
            } else {
                landing_m + UPPER_FLOOR_M
            };
            terrain_box(&mut out, "landing", x, x + landing, top, *width_m);
            x += landing_m;
            if *down {
                // Treads going down, lowest tread last; the floor is the last one.
                let dn = &g.down_tread_z_m;
                for (i, &h) in dn.iter().take(dn.len().saturating_sub(1)).enumerate() {
                    terrain_box(
                        &mut out,
                        &format!("stair_down_{i}"),
                        x,
                        x + run_m,
                        h,
                        *width_m,
                    );
                    x += run_m;
                }
            }
        }
        Terrain::Slope {
            start_x_m,
            angle_deg,
            length_m,
            width_m,
        } => {
            let th = angle_deg.to_radians();
            let t = 0.1;
            let c = [
                start_x_m + 0.5 * length_m * th.cos() + 0.5 * t * th.sin(),
                0.0,
                0.5 * length_m * th.sin() - 0.5 * t * th.cos(),
            ];
            let _ = writeln!(
                out,
                r#"    <geom name="ramp" class="terrain" type="box" pos="{}" size="{}" euler="0 {} 0"/>"#,
                v3(c),
                v3([0.5 * length_m, 0.5 * width_m, 0.5 * t]),
                -th
            );
            let x0 = start_x_m + length_m * th.cos();
            terrain_box(
                &mut out,
                "plateau",
                x0,
                x0 + UPPER_FLOOR_M,
                length_m * th.sin(),
                *width_m,
            );
        }
    }
    out
}

fn leg_xml(p: &RobotParams, leg: Leg, armature: f64) -> String {
    let i = leg.index();
    let s = leg.side_sign();
    let g = &p.geometry;
    let a = &p.actuator;
    let [abad_b, thigh_b, shank_b] = p.leg_links(leg);
    let hip_range = if leg.is_front() {
        p.limits.front_hip_rad
    } else {
        p.limits.rear_hip_rad
    };
    let hip_pos = [
        leg.front_sign() * g.hip_offset_x_m,
        s * g.hip_offset_y_m,
        0.0,
    ];
    let joint = |j: usize, axis: &str, range: [f64; 2]| {
        format!(
            r#"<joint name="{}" type="hinge" axis="{axis}" range="{} {}" armature="{armature}" damping="{}" frictionloss="{}"/>"#,
            joint_name(i, j),
            range[0],
            range[1],
            a.damping_nm_s_rad,
            a.dry_friction_nm
        )
    };
    let n = LEG_NAMES[i];
    let foot_r = g.foot_radius_m;
    let fs = leg.front_sign();
    // Hip cylinders on the abad link, axis along y.
    let hip_cylinders: String = HIP_CYLINDER_OFFSETS_Y_M
        .iter()
        .enumerate()
        .map(|(k, &y)| {
            let half = 0.5 * HIP_CYLINDER_LENGTH_M;
            format!(
                r#"<geom name="{n}_hip_cylinder_{k}" class="robot" type="cylinder" fromto="0 {} 0 0 {} 0" size="{}"/>"#,
                s * (y - half),
                s * (y + half),
                HIP_CYLINDER_RADIUS_M
            )
        })
        .collect::<Vec<_>>()
        .join("\n        ");
    // The shin: two capsules along SHIN_CAPSULE_POINTS_M (x forward, z down the knee-foot line).
    // The lower one ends 22 mm above and ahead of the foot centre (the old capsule ended 19 mm
    // above it), so on flat ground only the foot sphere touches unless the shin lies about flat.
    let shin: String = SHIN_CAPSULE_POINTS_M
        .windows(2)
        .enumerate()
        .map(|(k, w)| {
            format!(
                r#"<geom name="{n}_shank_geom_{k}" class="robot" type="capsule" fromto="{} 0 {} {} 0 {}" size="{}"/>"#,
                w[0][0], w[0][1], w[1][0], w[1][1], SHIN_CAPSULE_RADIUS_M
            )
        })
        .collect::<Vec<_>>()
        .join("\n            ");
    format!(
        r#"      {rotor_abad}
      <body name="{n}_abad" pos="{hip}">
        {j0}
        {in_abad}
        {hip_cylinders}
        {rotor_hip}
        <body name="{n}_thigh" pos="0 {l1} 0">
          {j1}
          {in_thigh}
          {rotor_knee}
          <geom name="{n}_thigh_geom" class="robot" type="capsule" fromto="0 0 0 0 0 {neg_l2}" size="{tr}"/>
          <body name="{n}_shank" pos="0 0 {neg_l2}">
            {j2}
            {in_shank}
            {shin}
            <geom name="{n}_knee_sphere" class="robot" type="sphere" pos="{knee_pos}" size="{knee_r}"/>
            <geom name="{n}_foot" class="foot" type="sphere" pos="0 0 {neg_l3}" size="{foot_r}"/>
            <site name="{n}_foot_site" pos="0 0 {neg_l3}"/>
          </body>
        </body>
      </body>
"#,
        // Each rotor hangs on the body carrying its stator (abad: trunk, hip: abad link, knee:
        // thigh), on its joint's axis; its reflected spin inertia is the joint armature.
        rotor_abad = rotor_body(
            &format!("{n}_abad_rotor"),
            [
                hip_pos[0] - fs * p.rotor.abad_rotor_inboard_m,
                hip_pos[1],
                hip_pos[2]
            ],
            p,
            0
        ),
        hip = v3(hip_pos),
        j0 = joint(0, "1 0 0", p.limits.abad_rad),
        in_abad = inertial(&abad_b),
        rotor_hip = rotor_body(
            &format!("{n}_hip_rotor"),
            [0.0, s * p.rotor.hip_rotor_out_m, 0.0],
            p,
            1
        ),
        l1 = s * g.abad_link_m,
        j1 = joint(1, "0 -1 0", hip_range),
        in_thigh = inertial(&thigh_b),
        rotor_knee = rotor_body(
            &format!("{n}_knee_rotor"),
            [0.0, s * (p.rotor.knee_rotor_out_m - g.abad_link_m), 0.0],
            p,
            1
        ),
        neg_l2 = -g.thigh_m,
        tr = THIGH_CAPSULE_RADIUS_M,
        j2 = joint(2, "0 -1 0", p.limits.knee_rad),
        in_shank = inertial(&shank_b),
        knee_pos = v3(KNEE_SPHERE_POS_M),
        knee_r = KNEE_SPHERE_RADIUS_M,
        neg_l3 = -g.shank_m,
    )
}

/// Inputs of the model text besides the robot and the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MjcfOptions {
    pub timestep_s: f64,
    pub noslip_iterations: u32,
    pub imu_position_body_m: [f64; 3],
}

/// The whole MJCF document. Randomised stair geometry comes from the scenario seed's own
/// stream (`crate::stairs`), not from the noise generator.
pub fn build_mjcf(p: &RobotParams, scenario: &Scenario, opts: &MjcfOptions) -> String {
    let armature = p.rotor.reflected_inertia_kg_m2();
    let legs: String = Leg::ALL.iter().map(|l| leg_xml(p, *l, armature)).collect();
    let world = world_geoms(scenario);
    let mu = scenario.friction;
    let head: String = HEAD_BOXES_M
        .iter()
        .enumerate()
        .map(|(k, (pos, size))| {
            format!(
                "      <geom name=\"head_geom_{k}\" class=\"robot\" type=\"box\" pos=\"{}\" size=\"{}\"/>\n",
                v3(*pos),
                v3(size.map(|l| 0.5 * l))
            )
        })
        .collect();
    format!(
        r#"<mujoco model="cyberdog2_{name}">
  <compiler angle="radian" autolimits="true"/>
  <!-- Contact: default soft friction lets PD-stood feet creep outward 1-1.5 cm in 5 s; noslip
       iterations post-process the friction forces to remove that slip. implicitfast treats the
       joint damping implicitly. -->
  <option timestep="{dt}" integrator="implicitfast" noslip_iterations="{noslip}"/>
  <default>
    <default class="robot">
      <geom contype="1" conaffinity="0" condim="3" friction="0.5 0.005 0.0001"/>
    </default>
    <default class="foot">
      <geom contype="1" conaffinity="0" condim="3" friction="0.5 0.005 0.0001"/>
    </default>
    <!-- Terrain has priority so its friction (the scenario's) is the one used in every contact;
         robot geoms never collide with each other (contype/conaffinity). -->
    <default class="terrain">
      <geom contype="0" conaffinity="1" condim="3" priority="1" group="{terrain_group}" friction="{mu} 0.005 0.0001"/>
    </default>
  </default>
  <worldbody>
{world}    <body name="{trunk}" pos="0 0 0.3">
      <freejoint name="root"/>
      {in_trunk}
      <geom name="trunk_geom" class="robot" type="box" pos="{trunk_pos}" size="{trunk_half}"/>
{head}      <site name="{imu}" pos="{imu_pos}"/>
{legs}    </body>
  </worldbody>
  <sensor>
    <framequat name="imu_quat" objtype="site" objname="{imu}"/>
    <gyro name="imu_gyro" site="{imu}"/>
    <accelerometer name="imu_accel" site="{imu}"/>
  </sensor>
</mujoco>
"#,
        name = scenario.name,
        dt = opts.timestep_s,
        noslip = opts.noslip_iterations,
        trunk = TRUNK_BODY,
        in_trunk = inertial(&p.trunk),
        trunk_half = v3(TRUNK_BOX_SIZE_M.map(|l| 0.5 * l)),
        trunk_pos = v3(TRUNK_BOX_POS_M),
        imu = IMU_SITE,
        imu_pos = v3(opts.imu_position_body_m),
        terrain_group = TERRAIN_GEOM_GROUP,
    )
}
