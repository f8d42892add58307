//! systemd's service notifications (`Type=notify`, `WatchdogSec`): READY=1 once every service
//! is up, then WATCHDOG=1 at half the watchdog period but only while supervision is healthy
//! (no service given up after its restart budget), so systemd restarts a stack that can no
//! longer look after itself, or an orchestrator whose loop hangs. Without $NOTIFY_SOCKET (not
//! started by systemd) every call does nothing.

use std::time::{Duration, Instant};

/// The notifier of one `stairdog up`.
pub struct Notifier {
    /// Watchdog period asked for by systemd ($WATCHDOG_USEC), if any.
    watchdog: Option<Duration>,
    last_ping: Option<Instant>,
    reported_unhealthy: bool,
}

impl Notifier {
    /// Reads the watchdog period from the environment.
    pub fn from_env() -> Self {
        Notifier {
            watchdog: sd_notify::watchdog_enabled(),
            last_ping: None,
            reported_unhealthy: false,
        }
    }

    /// Every service is up and supervised.
    pub fn ready(&mut self, services: usize) {
        let status = format!("supervising {services} services");
        let _ = sd_notify::notify(&[
            sd_notify::NotifyState::Ready,
            sd_notify::NotifyState::Status(&status),
        ]);
        self.last_ping = None;
    }

    /// Called every supervision cycle: pings the watchdog while `healthy`.
    pub fn cycle(&mut self, healthy: bool, why_not: impl FnOnce() -> String) {
        let Some(period) = self.watchdog else {
            return;
        };
        if !healthy {
            if !self.reported_unhealthy {
                self.reported_unhealthy = true;
                let status = format!("unhealthy, watchdog no longer fed: {}", why_not());
                let _ = sd_notify::notify(&[sd_notify::NotifyState::Status(&status)]);
            }
            return;
        }
        if self.last_ping.is_none_or(|t| t.elapsed() >= period / 2) {
            self.last_ping = Some(Instant::now());
            let _ = sd_notify::notify(&[sd_notify::NotifyState::Watchdog]);
        }
    }

    /// The run is stopping.
    pub fn stopping(&mut self) {
        let _ = sd_notify::notify(&[sd_notify::NotifyState::Stopping]);
    }
}
