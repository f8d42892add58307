//! Waiting for a notification until an exact instant. `Listener::timed_wait` is a socket
//! timeout in jiffies (NOTES.md: 1 ms -> 5.8 ms) and the WaitSet's epoll rounds every timeout up
//! to whole milliseconds; a wait of 1.5 ms inside a 2 ms tick must end on time. iceoryx2's
//! `FileDescriptorSet` waits with select(2), whose timeout is a timeval (a high-resolution
//! timer). No allocation per wait.

use crate::Listener;
use iceoryx2::prelude::SynchronousMultiplexing;
use iceoryx2::service::Service;
pub use iceoryx2_bb_posix::file_descriptor_set::FileDescriptorSet;
use iceoryx2_bb_posix::file_descriptor_set::FileEvent;
use std::time::Instant;

/// Sleeps until a notification of `listener` comes or `deadline` passes, whichever is first,
/// then drains the pending notifications; `set` holds `listener` (added by the caller, whose
/// guard outlives the waits). True if woken by a notification (an interrupt counts as a timeout).
pub fn until<S: Service>(set: &FileDescriptorSet, listener: &Listener<S>, deadline: Instant) -> bool
where
    Listener<S>: SynchronousMultiplexing,
{
    let Some(left) = deadline.checked_duration_since(Instant::now()) else {
        return false;
    };
    let woken = set
        .timed_wait(left, FileEvent::Read, |_| {})
        .is_ok_and(|n| n > 0);
    let _ = listener.try_wait(|_| {});
    woken
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn a_wait_without_notification_ends_at_its_deadline_and_a_notification_wakes_it() {
        let prefix = format!("sdtw{}_", std::process::id());
        let node = crate::open_node(&prefix, "wait_test").expect("node");
        let topic = shm_types::topics::JOINT_COMMAND;
        let listener = crate::doorbell(&node, &topic).expect("listener");
        let set = FileDescriptorSet::new();
        let _guard = set.add(&listener).expect("add");
        // No notification: false, and not before the deadline (how soon after is measured in
        // profiling runs, not asserted: the machine is shared).
        let t0 = Instant::now();
        assert!(!until(&set, &listener, t0 + Duration::from_micros(1500)));
        assert!(t0.elapsed() >= Duration::from_micros(1500));
        // A deadline already past: at once.
        assert!(!until(&set, &listener, t0));
        let mut publisher = crate::LatestPublisher::new(&node, &topic).expect("publisher");
        publisher
            .publish(<shm_types::JointCommandV1 as shm_types::Zeroed>::zeroed())
            .expect("publish");
        assert!(until(
            &set,
            &listener,
            Instant::now() + Duration::from_secs(5)
        ));
        // Drained: the next wait times out again.
        assert!(!until(
            &set,
            &listener,
            Instant::now() + Duration::from_millis(1)
        ));
        drop(publisher);
        drop(_guard);
        drop(listener);
        drop(node);
        let _ = crate::remove_domain_files(&prefix);
    }
}
