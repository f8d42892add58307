//! Swing foot trajectory in the world frame.
//!
//! Each coordinate follows a quintic Bezier ease (control points 0,0,0,1,1,1, i.e. the
//! minimum-jerk polynomial): zero velocity and acceleration at lift-off, apex and landing, so
//! the feed-forward velocity and acceleration are continuous everywhere. x/y go from lift-off to
//! landing; z rises to the apex (`height` above the higher of the two ends) in the first half and
//! falls to the landing in the second. With `depth > 0` (stairs down) that nominal swing is
//! squeezed into the first `1 - descent_fraction` of the swing and the foot keeps descending by
//! `depth` below the nominal landing during the rest (SPEC 2.3).

use nalgebra::Vector3;

/// Quintic ease and its first two derivatives at s in [0, 1].
pub(crate) fn min_jerk(s: f64) -> (f64, f64, f64) {
    let s2 = s * s;
    let s3 = s2 * s;
    let b = s3 * (10.0 - 15.0 * s + 6.0 * s2);
    let db = 30.0 * s2 * (1.0 - s) * (1.0 - s);
    let ddb = 60.0 * s * (1.0 - 3.0 * s + 2.0 * s2);
    (b, db, ddb)
}

/// Position, velocity and acceleration of the swing foot, world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwingSample {
    /// Foot position.
    pub p_world_m: Vector3<f64>,
    /// True time derivative of `p_world_m`.
    pub v_world_m_s: Vector3<f64>,
    /// True time derivative of `v_world_m_s`.
    pub a_world_m_s2: Vector3<f64>,
}

/// One swing from lift-off to landing (plus optional descent).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwingTrajectory {
    /// Foot position at lift-off.
    pub start_world_m: Vector3<f64>,
    /// Nominal landing point (on the support plane).
    pub landing_world_m: Vector3<f64>,
    /// Apex above max(start z, landing z).
    pub height_m: f64,
    /// Extra descent below the landing point at the end of the swing (0 = none).
    pub depth_m: f64,
    /// Fraction of the swing used by the descent when `depth_m > 0`, in (0, 1).
    pub descent_fraction: f64,
    /// Swing duration.
    pub duration_s: f64,
}

impl SwingTrajectory {
    /// Fraction of the swing used by the nominal lift-off -> landing part.
    fn nominal_fraction(&self) -> f64 {
        if self.depth_m > 0.0 {
            1.0 - self.descent_fraction
        } else {
            1.0
        }
    }

    /// The trajectory at swing phase `phase` (clamped to [0, 1]).
    pub fn sample(&self, phase: f64) -> SwingSample {
        let phase = phase.clamp(0.0, 1.0);
        let nominal = self.nominal_fraction();
        let p0 = self.start_world_m;
        let pf = self.landing_world_m;
        if phase > nominal {
            // Descent: xy held at the landing point, z goes down by depth.
            let span_s = self.duration_s * (1.0 - nominal);
            let (b, db, ddb) = min_jerk((phase - nominal) / (1.0 - nominal));
            return SwingSample {
                p_world_m: Vector3::new(pf.x, pf.y, pf.z - self.depth_m * b),
                v_world_m_s: Vector3::new(0.0, 0.0, -self.depth_m * db / span_s),
                a_world_m_s2: Vector3::new(0.0, 0.0, -self.depth_m * ddb / (span_s * span_s)),
            };
        }
        let span_s = self.duration_s * nominal;
        let u = phase / nominal;
        let (b, db, ddb) = min_jerk(u);
        let d = pf - p0;
        let mut p = p0 + d * b;
        let mut v = d * (db / span_s);
        let mut a = d * (ddb / (span_s * span_s));
        // z: two halves, each over half the nominal span (d/dt of the half-phase is 2 / span).
        let apex = p0.z.max(pf.z) + self.height_m;
        let half_s = 0.5 * span_s;
        let (z_from, z_to, w) = if u < 0.5 {
            (p0.z, apex, 2.0 * u)
        } else {
            (apex, pf.z, 2.0 * u - 1.0)
        };
        let (bz, dbz, ddbz) = min_jerk(w);
        p.z = z_from + (z_to - z_from) * bz;
        v.z = (z_to - z_from) * dbz / half_s;
        a.z = (z_to - z_from) * ddbz / (half_s * half_s);
        SwingSample {
            p_world_m: p,
            v_world_m_s: v,
            a_world_m_s2: a,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn traj(depth_m: f64) -> SwingTrajectory {
        SwingTrajectory {
            start_world_m: Vector3::new(0.20, -0.13, 0.01),
            landing_world_m: Vector3::new(0.31, -0.11, -0.03),
            height_m: 0.05,
            depth_m,
            descent_fraction: 0.4,
            duration_s: 0.15,
        }
    }

    /// Central differences in time over the whole swing; 1e-6 s steps.
    fn check_derivatives(t: &SwingTrajectory) {
        let h_s = 1e-6;
        let n = 997;
        for i in 1..n {
            let time_s = t.duration_s * i as f64 / n as f64;
            let at = |ts: f64| t.sample(ts / t.duration_s);
            let (m, c, p) = (at(time_s - h_s), at(time_s), at(time_s + h_s));
            let v_fd = (p.p_world_m - m.p_world_m) / (2.0 * h_s);
            let a_fd = (p.v_world_m_s - m.v_world_m_s) / (2.0 * h_s);
            let v_err = (v_fd - c.v_world_m_s).norm();
            let a_err = (a_fd - c.a_world_m_s2).norm();
            assert!(
                v_err < 1e-6 * (1.0 + c.v_world_m_s.norm()),
                "v at {time_s}: {v_err}"
            );
            assert!(
                a_err < 1e-4 * (1.0 + c.a_world_m_s2.norm()),
                "a at {time_s}: {a_err}"
            );
        }
    }

    #[test]
    fn velocity_and_acceleration_match_finite_differences() {
        check_derivatives(&traj(0.0));
        check_derivatives(&traj(0.075));
    }

    #[test]
    fn starts_and_ends_at_the_given_points_at_rest() {
        let t = traj(0.0);
        let s0 = t.sample(0.0);
        let s1 = t.sample(1.0);
        assert!((s0.p_world_m - t.start_world_m).norm() < 1e-15);
        assert!((s1.p_world_m - t.landing_world_m).norm() < 1e-15);
        assert!(s0.v_world_m_s.norm() < 1e-15 && s1.v_world_m_s.norm() < 1e-15);
        // Out-of-range phases clamp instead of extrapolating.
        assert_eq!(t.sample(1.3).p_world_m, s1.p_world_m);
    }

    #[test]
    fn apex_is_height_above_the_higher_end() {
        for (z0, zf) in [(0.01, -0.03), (-0.05, 0.08), (0.0, 0.0)] {
            let mut t = traj(0.0);
            t.start_world_m.z = z0;
            t.landing_world_m.z = zf;
            let max_z = (0..=10_000)
                .map(|i| t.sample(f64::from(i) / 10_000.0).p_world_m.z)
                .fold(f64::MIN, f64::max);
            assert!((max_z - (z0.max(zf) + t.height_m)).abs() < 1e-9, "{max_z}");
            assert!((t.sample(0.5).p_world_m.z - max_z).abs() < 1e-9);
        }
    }

    #[test]
    fn depth_descends_after_the_nominal_landing() {
        let t = traj(0.075);
        let at_nominal = t.sample(0.6);
        assert!((at_nominal.p_world_m - t.landing_world_m).norm() < 1e-12);
        let end = t.sample(1.0);
        assert!((end.p_world_m.z - (t.landing_world_m.z - 0.075)).abs() < 1e-12);
        assert!((end.p_world_m.x - t.landing_world_m.x).abs() < 1e-12);
        // Monotone descent in the last 40 %.
        let mut prev = at_nominal.p_world_m.z;
        for i in 1..=100 {
            let z = t.sample(0.6 + 0.4 * f64::from(i) / 100.0).p_world_m.z;
            assert!(z <= prev + 1e-15);
            prev = z;
        }
    }
}
