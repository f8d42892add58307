//! The stair swing going up: the foot rises before it advances. z rises to the apex over the
//! first `apex_phase` of the swing and descends over the rest; x/y move only from `across_from`
//! to `across_to`. CyberDog's stair swing is a strict T (up 30 %, across 30 %, down 40 %); over
//! a 0.15 m lift in a 0.24 s swing that asks ~190 m/s^2 of the foot, beyond the 12 N m knee
//! (measured in simulation: the swing lagged its target by centimetres and the force estimate
//! read 50-90 N "contacts" from the leg's own acceleration). Overlapping the three moves keeps
//! the rule that matters (a toe low near a riser rises before it moves forward) at a third of
//! the acceleration. Each move is minimum-jerk (zero velocity and acceleration at its ends).

use nalgebra::Vector3;

use crate::swing::{SwingSample, min_jerk};

/// One stair swing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TSwing {
    pub start_world_m: Vector3<f64>,
    pub landing_world_m: Vector3<f64>,
    /// Absolute apex height (world z), at least the higher end.
    pub apex_z_m: f64,
    /// Swing phase of the apex.
    pub apex_phase: f64,
    /// Swing phases between which the foot moves horizontally.
    pub across_from: f64,
    pub across_to: f64,
    pub duration_s: f64,
}

/// Position, velocity and acceleration of a minimum-jerk move from `a` to `b` over the phases
/// [f0, f1] of a swing lasting `duration_s`, at `phase` (held before and after).
fn ease(a: f64, b: f64, f0: f64, f1: f64, phase: f64, duration_s: f64) -> (f64, f64, f64) {
    let span_s = (f1 - f0) * duration_s;
    let (s, ds, dds) = min_jerk(((phase - f0) / (f1 - f0)).clamp(0.0, 1.0));
    let d = b - a;
    (a + d * s, d * ds / span_s, d * dds / (span_s * span_s))
}

impl TSwing {
    /// The trajectory at swing phase `phase` (clamped to [0, 1]).
    pub fn sample(&self, phase: f64) -> SwingSample {
        let phase = phase.clamp(0.0, 1.0);
        let (p0, pf) = (self.start_world_m, self.landing_world_m);
        let apex = self.apex_z_m.max(p0.z).max(pf.z);
        let (f0, f1, t) = (self.across_from, self.across_to, self.duration_s);
        let (x, vx, ax) = ease(p0.x, pf.x, f0, f1, phase, t);
        let (y, vy, ay) = ease(p0.y, pf.y, f0, f1, phase, t);
        let (z, vz, az) = if phase < self.apex_phase {
            ease(p0.z, apex, 0.0, self.apex_phase, phase, t)
        } else {
            ease(apex, pf.z, self.apex_phase, 1.0, phase, t)
        };
        SwingSample {
            p_world_m: Vector3::new(x, y, z),
            v_world_m_s: Vector3::new(vx, vy, vz),
            a_world_m_s2: Vector3::new(ax, ay, az),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t() -> TSwing {
        TSwing {
            start_world_m: Vector3::new(0.7, -0.1, 0.0),
            landing_world_m: Vector3::new(0.88, -0.1, 0.12),
            apex_z_m: 0.19,
            apex_phase: 0.5,
            across_from: 0.25,
            across_to: 0.8,
            duration_s: 0.24,
        }
    }

    #[test]
    fn ends_apex_and_the_rise_before_the_advance_are_where_they_should_be() {
        let s = t();
        assert!((s.sample(0.0).p_world_m - s.start_world_m).norm() < 1e-12);
        assert!((s.sample(1.0).p_world_m - s.landing_world_m).norm() < 1e-12);
        assert!((s.sample(0.5).p_world_m.z - 0.19).abs() < 1e-12);
        // No forward motion before across_from, while the foot rises half way.
        for k in 0..=25 {
            let p = s.sample(k as f64 / 100.0).p_world_m;
            assert!((p.x - 0.7).abs() < 1e-12);
        }
        assert!((s.sample(0.25).p_world_m.z - 0.095).abs() < 1e-12);
        // Across done before the last fifth: the foot comes straight down onto the tread.
        for k in 80..=100 {
            assert!((s.sample(k as f64 / 100.0).p_world_m.x - 0.88).abs() < 1e-12);
        }
    }

    #[test]
    fn velocity_and_acceleration_are_the_time_derivatives() {
        let s = t();
        let dt = 1e-6;
        for k in 1..100 {
            let ph = k as f64 / 100.0 + 0.001;
            let a = s.sample(ph);
            let b = s.sample(ph + dt / s.duration_s);
            let v_fd = (b.p_world_m - a.p_world_m) / dt;
            let a_fd = (b.v_world_m_s - a.v_world_m_s) / dt;
            assert!((v_fd - a.v_world_m_s).norm() < 1e-3, "phase {ph}");
            assert!((a_fd - a.a_world_m_s2).norm() < 1e-1, "phase {ph}");
        }
    }
}
