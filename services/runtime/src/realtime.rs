//! Real-time set-up of a service process on the robot: SCHED_FIFO for the loop thread and
//! locked memory (no page faults in the loop). Asked for with `--rt-priority`; a request that
//! cannot be granted is an error at start, never a silent downgrade.

use nix::sys::mman::{MlockAllFlags, mlockall};
use thiserror::Error;
use thread_priority::ThreadPriority;
use thread_priority::unix::{
    NormalThreadSchedulePolicy, RealtimeThreadSchedulePolicy, ScheduleParams, ThreadSchedulePolicy,
    set_thread_priority_and_policy, thread_native_id,
};

/// The real-time request could not be granted.
#[derive(Debug, Error)]
pub enum RealtimeSetupError {
    /// Priority outside SCHED_FIFO's 1..=99.
    #[error("--rt-priority {0}: must be in 1..=99")]
    Range(u8),
    /// mlockall refused (RLIMIT_MEMLOCK or missing CAP_IPC_LOCK).
    #[error("mlockall failed: {0} (raise LimitMEMLOCK or grant CAP_IPC_LOCK)")]
    Lock(nix::Error),
    /// sched_setscheduler refused (RLIMIT_RTPRIO or missing CAP_SYS_NICE).
    #[error(
        "SCHED_FIFO priority {priority} refused: {detail} (raise LimitRTPRIO or grant CAP_SYS_NICE)"
    )]
    Priority {
        /// Requested priority.
        priority: u8,
        /// The OS error.
        detail: String,
    },
}

/// Lock all memory and run the calling thread under SCHED_FIFO at `priority`.
pub fn make_current_thread_realtime(priority: u8) -> Result<(), RealtimeSetupError> {
    if !(1..=99).contains(&priority) {
        return Err(RealtimeSetupError::Range(priority));
    }
    mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE)
        .map_err(RealtimeSetupError::Lock)?;
    set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::from_posix(ScheduleParams {
            sched_priority: i32::from(priority),
        }),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    )
    .map_err(|e| RealtimeSetupError::Priority {
        priority,
        detail: format!("{e:?}"),
    })
}

/// Run the calling thread under the normal scheduler (SCHED_OTHER): for a helper thread of a
/// real-time process (it inherits SCHED_FIFO from its creator) that must never preempt the
/// loops, e.g. a log writer. Lowering a priority needs no privilege.
pub fn make_current_thread_normal() -> Result<(), RealtimeSetupError> {
    set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::from_posix(ScheduleParams { sched_priority: 0 }),
        ThreadSchedulePolicy::Normal(NormalThreadSchedulePolicy::Other),
    )
    .map_err(|e| RealtimeSetupError::Priority {
        priority: 0,
        detail: format!("{e:?}"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn out_of_range_priorities_are_refused_before_any_system_call() {
        for p in [0, 100, 255] {
            assert!(matches!(
                make_current_thread_realtime(p),
                Err(RealtimeSetupError::Range(q)) if q == p
            ));
        }
    }
}
