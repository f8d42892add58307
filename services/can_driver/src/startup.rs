//! Motor start-up that is confirmed, not assumed: send stop + clear faults (optionally set
//! zero), then enable, then wait until every motor's own reply says it is enabled. A batch
//! lost on the bus (a CAN error frame, a bus-off, or in simulation a batch overwritten before
//! the motors read it) would otherwise leave a motor in reset mode while the driver believes
//! it drives it: the robot lies limp and nothing reports why. Unconfirmed motors get the whole
//! sequence again, a bounded number of times; then start-up fails with the joints named.

use serde::Deserialize;

use crate::NUM_JOINTS;
use crate::config::ConfigValidateError;
use crate::protocol::{MODE_NOT_REPORTED, MODE_RUN};

/// How long to wait for the motors to confirm, and how often to try.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartupConfig {
    /// Ticks after the enable batch within which every motor must report run mode.
    pub enable_confirm_ticks: u32,
    /// Times the whole sequence is sent before start-up fails (>= 1).
    pub enable_attempts: u32,
}

impl StartupConfig {
    pub fn validate(&self) -> Result<(), ConfigValidateError> {
        let invalid = |field: &str, reason: &str| ConfigValidateError::Invalid {
            field: format!("startup.{field}"),
            reason: reason.to_owned(),
        };
        if self.enable_confirm_ticks == 0 {
            return Err(invalid("enable_confirm_ticks", "must be >= 1"));
        }
        if self.enable_attempts == 0 {
            return Err(invalid("enable_attempts", "must be >= 1"));
        }
        Ok(())
    }
}

/// What the driver sends this tick while starting.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StartupStep {
    /// Batch `i` of the start-up sequence.
    SendBatch(usize),
    /// Waiting for confirmation: send damping motion frames (a reply carries the motor's mode).
    AwaitConfirmation,
    /// Every motor reported enabled: drive the motors from this tick on.
    Running,
    /// Every attempt used up; the bits of `not_enabled` name the joints (bit j = joint j).
    Failed { not_enabled: u16 },
}

/// The start-up state machine. Pure: the caller passes what the replies said this tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Startup {
    cfg: StartupConfig,
    sequence_len: usize,
    /// Next batch to send; `sequence_len` once the sequence is out.
    next_batch: usize,
    /// Ticks waited since the enable batch went out.
    waited_ticks: u32,
    /// Sequences sent so far (1 = the first).
    attempts: u32,
    done: Option<StartupStep>,
}

impl Startup {
    pub fn new(cfg: StartupConfig, sequence_len: usize) -> Self {
        Self {
            cfg,
            sequence_len,
            next_batch: 0,
            waited_ticks: 0,
            attempts: 1,
            done: None,
        }
    }

    /// Sequences sent beyond the first (the retries a lost batch cost).
    pub fn retries(&self) -> u32 {
        self.attempts - 1
    }

    /// Whether the motors are confirmed enabled.
    pub fn running(&self) -> bool {
        self.done == Some(StartupStep::Running)
    }

    /// One tick. `mode` and `ticks_since_reply` are the latest decoded replies per joint.
    pub fn step(
        &mut self,
        mode: &[u8; NUM_JOINTS],
        ticks_since_reply: &[u32; NUM_JOINTS],
    ) -> StartupStep {
        if let Some(done) = self.done {
            return done;
        }
        if self.next_batch < self.sequence_len {
            let i = self.next_batch;
            self.next_batch += 1;
            self.waited_ticks = 0;
            return StartupStep::SendBatch(i);
        }
        self.waited_ticks += 1;
        let not_enabled = not_enabled_mask(mode, ticks_since_reply, self.waited_ticks);
        if not_enabled == 0 {
            self.done = Some(StartupStep::Running);
            return StartupStep::Running;
        }
        if self.waited_ticks < self.cfg.enable_confirm_ticks {
            return StartupStep::AwaitConfirmation;
        }
        if self.attempts >= self.cfg.enable_attempts {
            let failed = StartupStep::Failed { not_enabled };
            self.done = Some(failed);
            return failed;
        }
        self.attempts += 1;
        self.next_batch = 1;
        self.waited_ticks = 0;
        StartupStep::SendBatch(0)
    }
}

/// Joints not confirmed enabled: no reply since the enable batch, or a reply whose mode is not
/// run. A protocol that does not report the mode (MIT) confirms with any reply after enabling.
fn not_enabled_mask(
    mode: &[u8; NUM_JOINTS],
    ticks_since_reply: &[u32; NUM_JOINTS],
    waited_ticks: u32,
) -> u16 {
    let mut mask = 0u16;
    for j in 0..NUM_JOINTS {
        let replied_since_enable = ticks_since_reply[j] < waited_ticks;
        let enabled = mode[j] == MODE_RUN || mode[j] == MODE_NOT_REPORTED;
        if !(replied_since_enable && enabled) {
            mask |= 1 << j;
        }
    }
    mask
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::MODE_RESET;

    const CFG: StartupConfig = StartupConfig {
        enable_confirm_ticks: 3,
        enable_attempts: 2,
    };

    #[test]
    fn runs_once_every_motor_reports_run_mode_after_the_enable() {
        let mut s = Startup::new(CFG, 2);
        let reset = [MODE_RESET; NUM_JOINTS];
        assert_eq!(s.step(&reset, &[0; NUM_JOINTS]), StartupStep::SendBatch(0));
        assert_eq!(s.step(&reset, &[0; NUM_JOINTS]), StartupStep::SendBatch(1));
        // A run-mode reply from before the enable went out does not count.
        assert_eq!(
            s.step(&[MODE_RUN; NUM_JOINTS], &[1; NUM_JOINTS]),
            StartupStep::AwaitConfirmation
        );
        assert_eq!(
            s.step(&[MODE_RUN; NUM_JOINTS], &[0; NUM_JOINTS]),
            StartupStep::Running
        );
        assert!(s.running());
        assert_eq!(s.retries(), 0);
        // Once running it stays running, whatever the replies say (health is the leg check's).
        assert_eq!(s.step(&reset, &[9; NUM_JOINTS]), StartupStep::Running);
    }

    #[test]
    fn a_lost_enable_is_sent_again_then_start_up_fails_naming_the_joints() {
        let mut s = Startup::new(CFG, 2);
        let mut mode = [MODE_RUN; NUM_JOINTS];
        mode[4] = MODE_RESET; // FL hip never enables.
        let fresh = [0; NUM_JOINTS];
        assert_eq!(s.step(&mode, &fresh), StartupStep::SendBatch(0));
        assert_eq!(s.step(&mode, &fresh), StartupStep::SendBatch(1));
        assert_eq!(s.step(&mode, &fresh), StartupStep::AwaitConfirmation);
        assert_eq!(s.step(&mode, &fresh), StartupStep::AwaitConfirmation);
        assert_eq!(s.step(&mode, &fresh), StartupStep::SendBatch(0));
        assert_eq!(s.retries(), 1);
        assert_eq!(s.step(&mode, &fresh), StartupStep::SendBatch(1));
        for _ in 0..2 {
            assert_eq!(s.step(&mode, &fresh), StartupStep::AwaitConfirmation);
        }
        let failed = StartupStep::Failed {
            not_enabled: 1 << 4,
        };
        assert_eq!(s.step(&mode, &fresh), failed);
        assert_eq!(s.step(&mode, &fresh), failed);
        assert!(!s.running());
    }

    #[test]
    fn a_silent_motor_is_not_confirmed_even_on_a_protocol_without_modes() {
        let mut s = Startup::new(CFG, 1);
        let mit = [MODE_NOT_REPORTED; NUM_JOINTS];
        let mut age = [0; NUM_JOINTS];
        age[11] = u32::MAX;
        assert_eq!(s.step(&mit, &age), StartupStep::SendBatch(0));
        assert_eq!(s.step(&mit, &age), StartupStep::AwaitConfirmation);
        age[11] = 0;
        assert_eq!(s.step(&mit, &age), StartupStep::Running);
    }

    #[test]
    fn zero_ticks_or_attempts_are_refused() {
        let mut c = CFG;
        c.enable_attempts = 0;
        assert!(c.validate().is_err());
        c = CFG;
        c.enable_confirm_ticks = 0;
        assert!(c.validate().is_err());
        assert!(CFG.validate().is_ok());
    }
}
