//! Leg servo of a swing (or a held) foot: a Cartesian PD toward a world target through J^T
//! plus a joint PD to the same target's inverse kinematics.

use super::*;

pub(super) fn swing_gains(p: &PlannerParams) -> ServoGains {
    ServoGains {
        kp_cartesian_n_m: p.swing.kp_cartesian_n_m,
        kd_cartesian_n_s_m: p.swing.kd_cartesian_n_s_m,
        joint_kp_nm_rad: p.swing.joint_kp_nm_rad,
        joint_kd_nm_s_rad: p.swing.joint_kd_nm_s_rad,
    }
}

/// Cartesian PD of the foot toward a world-frame target (J^T of the force) plus a joint PD to
/// the IK of the same target; `tau_extra_nm` is added (e.g. a support force).
#[allow(clippy::too_many_arguments)]
pub(super) fn servo_foot(
    ctx: &Ctx<'_>,
    leg: Leg,
    lk: &LegKinematics,
    body: &BodyKinematics,
    p_des_world_m: &Vector3<f64>,
    v_des_world_m_s: &Vector3<f64>,
    gains: &ServoGains,
    tau_extra_nm: Vector3<f64>,
    counters: &mut PlannerCounters,
) -> LegTargets {
    let rot_t = body.rot_body_to_world.transpose();
    let p_des_body = rot_t * (p_des_world_m - body.p_world_m);
    let v_des_rel =
        rot_t * (v_des_world_m_s - body.v_world_m_s) - body.omega_body_rad_s.cross(&p_des_body);
    let p_des_hip = p_des_body - ctx.hips_body_m[leg.index()];
    let force = diag(&gains.kp_cartesian_n_m) * (p_des_hip - lk.p_hip_m)
        + diag(&gains.kd_cartesian_n_s_m) * (v_des_rel - lk.v_rel_body_m_s);
    let tau = lk.jacobian.transpose() * force + tau_extra_nm;
    let (q_des, kp) = match inverse_kinematics(&ctx.robot.geometry, leg, &p_des_hip) {
        Ok(q) => (q, gains.joint_kp_nm_rad),
        Err(_) => {
            counters.ik_failures += 1;
            (lk.q_rad, [0.0; 3])
        }
    };
    LegTargets {
        q_des_rad: q_des,
        dq_des_rad_s: joint_velocity_for(&lk.jacobian, &v_des_rel),
        kp_nm_rad: kp,
        kd_nm_s_rad: gains.joint_kd_nm_s_rad,
        tau_nm: tau,
    }
}
