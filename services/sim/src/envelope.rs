//! The motor side's check of every motion frame that reaches a simulated motor: a value that is
//! non-finite or outside the robot's envelope counts as a bad command to the motors
//! (`bad_commands_to_motors` of the run summary; it must stay 0 whatever fault is injected,
//! since the driver's safety layer is what keeps such values off the wire).
//!
//! The envelope is the robot's, not the wire's (the wire spans wider ranges, e.g. CyberGear's
//! q over +-4 pi): q within the joint's limits (`RobotParams::limits`), |dq| up to the speed
//! where the motor's torque reaches zero, |tau_ff| up to the actuator's torque limit, kp and kd
//! up to the simulator's `[motor] command_kp_max_nm_rad` / `command_kd_max_nm_s_rad`. Each bound
//! is widened by one quantum of a 12-bit field over the motor's wire range (the coarsest field
//! of either protocol), so a value the driver clamped to a limit exactly is not counted for its
//! rounding on the wire.

use can_driver::protocol::{MotorCommand, MotorProtocol};
use robot::{Leg, RobotParams};

use crate::config::MotorModelParams;
use crate::motor_wire::MotorWire;

const JOINTS: usize = 12;

/// Per-joint bounds of a motion command, `[lo, hi]` each.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandEnvelope {
    q_rad: [[f64; 2]; JOINTS],
    dq_rad_s: [f64; 2],
    kp_nm_rad: [f64; 2],
    kd_nm_s_rad: [f64; 2],
    tau_nm: [f64; 2],
}

/// One quantum of a 12-bit field over `r`, the rounding a value may get on the wire.
fn quantum(r: [f64; 2]) -> f64 {
    (r[1] - r[0]) / 4095.0
}

fn widened(lo: f64, hi: f64, r: [f64; 2]) -> [f64; 2] {
    let q = quantum(r);
    [lo - q, hi + q]
}

impl CommandEnvelope {
    /// The envelope of `robot` (joints in the sim's order: leg-major, abad / hip / knee; the
    /// sim's motors use the controller convention) for the motors' `wire`.
    pub fn new(robot: &RobotParams, motor: &MotorModelParams, wire: &MotorWire) -> Self {
        let mut q_rad = [[0.0; 2]; JOINTS];
        for leg in Leg::ALL {
            let limits = robot.joint_limits_rad(leg);
            for (j, [lo, hi]) in limits.into_iter().enumerate() {
                let k = 3 * leg.index() + j;
                q_rad[k] = widened(lo, hi, wire.codecs[k].ranges().q_rad);
            }
        }
        // Every motor has the same ranges but for the CyberGear position range.
        let ranges = wire.codecs[0].ranges();
        let a = &robot.actuator;
        let dq = a.zero_torque_speed_rad_s;
        CommandEnvelope {
            q_rad,
            dq_rad_s: widened(-dq, dq, ranges.dq_rad_s),
            kp_nm_rad: widened(0.0, motor.command_kp_max_nm_rad, ranges.kp_nm_rad),
            kd_nm_s_rad: widened(0.0, motor.command_kd_max_nm_s_rad, ranges.kd_nm_s_rad),
            tau_nm: widened(-a.torque_max_nm, a.torque_max_nm, ranges.tau_nm),
        }
    }

    /// True when a value of `c` for `joint` is non-finite or outside the envelope.
    pub fn is_bad(&self, joint: usize, c: &MotorCommand) -> bool {
        let inside = |v: f64, [lo, hi]: [f64; 2]| v.is_finite() && v >= lo && v <= hi;
        let Some(q) = self.q_rad.get(joint) else {
            return true;
        };
        !(inside(c.q_rad, *q)
            && inside(c.dq_rad_s, self.dq_rad_s)
            && inside(c.kp_nm_rad, self.kp_nm_rad)
            && inside(c.kd_nm_s_rad, self.kd_nm_s_rad)
            && inside(c.tau_ff_nm, self.tau_nm))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use can_driver::protocol::ProtocolKind;

    fn envelope() -> CommandEnvelope {
        let robot = RobotParams::cyberdog2().expect("robot");
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/sim.toml");
        let model = crate::SimModelParams::load(&path).expect("sim.toml");
        CommandEnvelope::new(
            &robot,
            &model.motor,
            &MotorWire::defaults(ProtocolKind::CyberGear),
        )
    }

    /// A command in the middle of the knee's range with moderate gains.
    fn good() -> MotorCommand {
        MotorCommand {
            q_rad: 1.5,
            dq_rad_s: 0.0,
            kp_nm_rad: 40.0,
            kd_nm_s_rad: 1.0,
            tau_ff_nm: 2.0,
        }
    }

    #[test]
    fn a_command_inside_the_robot_envelope_is_good() {
        let e = envelope();
        assert!(!e.is_bad(2, &good()));
        // At the limits exactly (what the driver's clamps send) is still good.
        let edge = MotorCommand {
            q_rad: 2.5307,
            dq_rad_s: -31.0,
            kp_nm_rad: 150.0,
            kd_nm_s_rad: 5.0,
            tau_ff_nm: -12.0,
        };
        assert!(!e.is_bad(2, &edge));
    }

    #[test]
    fn every_field_out_of_range_or_non_finite_is_bad() {
        let e = envelope();
        type Spoil = fn(&mut MotorCommand);
        let cases: [(&str, Spoil); 8] = [
            ("knee q below its limit", |c| c.q_rad = 0.3),
            ("q non-finite", |c| c.q_rad = f64::NAN),
            ("dq beyond zero-torque speed", |c| c.dq_rad_s = 40.0),
            ("kp above the motor's maximum", |c| c.kp_nm_rad = 400.0),
            ("negative kd", |c| c.kd_nm_s_rad = -0.5),
            ("tau above torque_max", |c| c.tau_ff_nm = 13.0),
            ("tau infinite", |c| c.tau_ff_nm = f64::INFINITY),
            ("kd NaN", |c| c.kd_nm_s_rad = f64::NAN),
        ];
        for (what, edit) in cases {
            let mut c = good();
            edit(&mut c);
            assert!(e.is_bad(2, &c), "{what}: {c:?}");
        }
        // The same q is fine for a hip (its range includes 0.3) but not for a knee.
        let mut c = good();
        c.q_rad = 0.3;
        assert!(!e.is_bad(1, &c));
        assert!(e.is_bad(12, &good()), "no such joint");
    }
}
