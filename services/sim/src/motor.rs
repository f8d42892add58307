//! The motor model: what one CyberGear-class joint motor does with the last command it got.
//! Pure functions and plain state, evaluated at every physics substep.

/// Torque envelope of one joint (joint side, after the gearbox).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueSpeedLimits {
    pub torque_max_nm: f64,
    /// Full torque is available up to this joint speed ...
    pub full_torque_speed_rad_s: f64,
    /// ... and falls linearly to zero at this one (back-EMF reaches the supply voltage).
    pub zero_torque_speed_rad_s: f64,
}

/// The largest torque magnitude the motor can apply in the direction of `tau_sign` at speed `dq`.
///
/// The back-EMF limit only bites when the motor drives the motion (torque and velocity of the
/// same sign). Braking adds to the available current, so the braking quadrant keeps full torque.
pub fn available_torque_nm(limits: &TorqueSpeedLimits, tau_sign: f64, dq_rad_s: f64) -> f64 {
    let motoring = tau_sign * dq_rad_s > 0.0;
    if !motoring {
        return limits.torque_max_nm;
    }
    let speed = dq_rad_s.abs();
    if speed <= limits.full_torque_speed_rad_s {
        limits.torque_max_nm
    } else if speed >= limits.zero_torque_speed_rad_s {
        0.0
    } else {
        let span = limits.zero_torque_speed_rad_s - limits.full_torque_speed_rad_s;
        limits.torque_max_nm * (limits.zero_torque_speed_rad_s - speed) / span
    }
}

/// Clamps a requested torque to the torque-speed envelope.
pub fn clamp_torque_nm(limits: &TorqueSpeedLimits, tau_nm: f64, dq_rad_s: f64) -> f64 {
    if !tau_nm.is_finite() {
        return 0.0;
    }
    let max = available_torque_nm(limits, tau_nm.signum(), dq_rad_s);
    tau_nm.clamp(-max, max)
}

/// Rounds an angle to the encoder's resolution (the motor only knows its counts).
pub fn quantise_angle_rad(q_rad: f64, counts_per_rev: u32) -> f64 {
    let lsb = std::f64::consts::TAU / f64::from(counts_per_rev);
    (q_rad / lsb).round() * lsb
}

/// One motion command as the motor holds it: the motor-side PD law's inputs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PdCommand {
    pub q_rad: f64,
    pub dq_rad_s: f64,
    pub kp_nm_rad: f64,
    pub kd_nm_s_rad: f64,
    pub tau_ff_nm: f64,
}

/// The motor's operating mode as reported in feedback (CyberGear numbering).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotorMode {
    /// Disabled: zero torque.
    Reset = 0,
    /// Enabled and following commands (or damping after a command timeout).
    Run = 2,
}

/// What the motor is doing this substep; reported to tests through ground truth.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotorActivity {
    Disabled,
    Tracking,
    /// Enabled, but no motion frame within the timeout: kp = 0, kd = timeout damping.
    TimedOutDamping,
}

/// Per-motor state kept between substeps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorState {
    pub enabled: bool,
    /// The last motion command, if one arrived since enabling.
    pub command: Option<PdCommand>,
    /// Sim time of the last motion frame (or of enabling).
    pub last_command_time_s: f64,
    /// Encoder zero set by a SetZero request: measured = true - offset.
    pub zero_offset_rad: f64,
}

impl MotorState {
    pub const fn new() -> Self {
        Self {
            enabled: false,
            command: None,
            last_command_time_s: 0.0,
            zero_offset_rad: 0.0,
        }
    }
}

impl Default for MotorState {
    fn default() -> Self {
        Self::new()
    }
}

/// Timeout behaviour of the motor's own watchdog.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorWatchdog {
    pub command_timeout_s: f64,
    pub timeout_kd_nm_s_rad: f64,
}

/// The motor-side control law: PD + feed-forward on the motor's own measurements, falling back
/// to pure damping after the watchdog timeout, then clamped to the torque-speed envelope.
/// `q_meas_rad` is the quantised encoder angle in the motor's frame (after the zero offset).
pub fn motor_torque_nm(
    state: &MotorState,
    watchdog: &MotorWatchdog,
    limits: &TorqueSpeedLimits,
    now_s: f64,
    q_meas_rad: f64,
    dq_rad_s: f64,
) -> (f64, MotorActivity) {
    if !state.enabled {
        return (0.0, MotorActivity::Disabled);
    }
    let fresh = now_s - state.last_command_time_s <= watchdog.command_timeout_s;
    let (tau, activity) = match (state.command, fresh) {
        (Some(c), true) => (
            c.kp_nm_rad * (c.q_rad - q_meas_rad)
                + c.kd_nm_s_rad * (c.dq_rad_s - dq_rad_s)
                + c.tau_ff_nm,
            MotorActivity::Tracking,
        ),
        _ => (
            -watchdog.timeout_kd_nm_s_rad * dq_rad_s,
            MotorActivity::TimedOutDamping,
        ),
    };
    (clamp_torque_nm(limits, tau, dq_rad_s), activity)
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIM: TorqueSpeedLimits = TorqueSpeedLimits {
        torque_max_nm: 12.0,
        full_torque_speed_rad_s: 11.52,
        zero_torque_speed_rad_s: 31.0,
    };

    #[test]
    fn clamps_at_low_speed() {
        assert_eq!(clamp_torque_nm(&LIM, 30.0, 0.0), 12.0);
        assert_eq!(clamp_torque_nm(&LIM, -30.0, 5.0), -12.0);
        assert_eq!(clamp_torque_nm(&LIM, 3.5, 11.0), 3.5);
        assert_eq!(clamp_torque_nm(&LIM, f64::NAN, 0.0), 0.0);
    }

    #[test]
    fn torque_speed_curve_is_linear_between_corners() {
        // Motoring quadrant: limit falls linearly from 12 at 11.52 to 0 at 31 rad/s.
        let mid = 0.5 * (11.52 + 31.0);
        assert!((clamp_torque_nm(&LIM, 20.0, mid) - 6.0).abs() < 1e-12);
        assert!((clamp_torque_nm(&LIM, -20.0, -mid) + 6.0).abs() < 1e-12);
        assert_eq!(clamp_torque_nm(&LIM, 20.0, 11.52), 12.0);
        assert_eq!(clamp_torque_nm(&LIM, 20.0, 31.0), 0.0);
        assert_eq!(clamp_torque_nm(&LIM, 20.0, 40.0), 0.0);
        // Slope check by finite difference.
        let d = 1e-3;
        let slope = (clamp_torque_nm(&LIM, 20.0, 20.0 + d) - clamp_torque_nm(&LIM, 20.0, 20.0)) / d;
        assert!((slope + 12.0 / (31.0 - 11.52)).abs() < 1e-6);
        // Braking quadrant keeps full torque.
        assert_eq!(clamp_torque_nm(&LIM, -20.0, 25.0), -12.0);
    }

    #[test]
    fn encoder_quantisation_is_14_bit() {
        let lsb = std::f64::consts::TAU / 16384.0;
        let q = 0.123_456;
        let qq = quantise_angle_rad(q, 16384);
        assert!((q - qq).abs() <= 0.5 * lsb + 1e-15);
        assert!(((qq / lsb) - (qq / lsb).round()).abs() < 1e-9);
        assert_ne!(qq, q);
    }

    #[test]
    fn pd_law_watchdog_and_disable() {
        let wd = MotorWatchdog {
            command_timeout_s: 0.01,
            timeout_kd_nm_s_rad: 2.0,
        };
        let mut s = MotorState::new();
        assert_eq!(
            motor_torque_nm(&s, &wd, &LIM, 0.0, 0.1, 1.0),
            (0.0, MotorActivity::Disabled)
        );
        s.enabled = true;
        s.command = Some(PdCommand {
            q_rad: 0.5,
            dq_rad_s: 0.0,
            kp_nm_rad: 10.0,
            kd_nm_s_rad: 1.0,
            tau_ff_nm: 0.25,
        });
        let (tau, act) = motor_torque_nm(&s, &wd, &LIM, 0.005, 0.1, 1.0);
        assert_eq!(act, MotorActivity::Tracking);
        assert!((tau - (10.0 * 0.4 - 1.0 + 0.25)).abs() < 1e-12);
        let (tau, act) = motor_torque_nm(&s, &wd, &LIM, 0.0101, 0.1, 1.0);
        assert_eq!(act, MotorActivity::TimedOutDamping);
        assert!((tau + 2.0).abs() < 1e-12);
    }
}
