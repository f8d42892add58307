//! The process shell shared by every stairdog service.
//!
//! A service is a pure core (in its own crate) plus a thin `main.rs` built from these pieces:
//! - [`ServiceArgs`]: the command line every service binary accepts (`--prefix`, `--config`, ...).
//! - [`Shell`]: opens the iceoryx2 node in the run's domain, cleans stale resources left by crashed
//!   processes of the same domain, creates typed ports from `shm_types::topics`, installs the
//!   SIGINT/SIGTERM handler (ctrlc; iceoryx2's own signal handling is disabled), and runs the
//!   trigger loop ([`Shell::run`]): wait on the input's event (the listener's timed wait), call
//!   the service's step closure, publish, and publish a heartbeat at
//!   [`shm_types::topics::HEARTBEAT_HZ`]. Generic over the iceoryx2 flavour ([`Ipc`] between
//!   processes, [`Local`] between threads: [`Shell::in_thread`]), like every port.
//! - [`LatestPublisher`] / [`LatestSubscriber`]: "latest value" topics with a notification event.
//! - [`load_config`]: strict TOML config loading with errors that name the file and key.
//! - [`lookup`]: where a configuration file is found without `--config` ($STAIRDOG_CONFIG_DIR,
//!   /etc/stairdog, the source tree).
//! - [`realtime`]: SCHED_FIFO + mlockall for `--rt-priority` (the robot's deployment).
//! - [`percentile`]: the one percentile implementation of every report (hdrhistogram).
//! - [`clock`]: CLOCK_MONOTONIC timestamps and an absolute-time ticker for the robot's 500 Hz loop.
//!
//! Nothing here allocates per cycle (no WaitSet: iceoryx2's collects the triggered file
//! descriptors into a `Vec` per wait; noted in docs/ARCHITECTURE.md).

pub mod clock;
mod config;
mod domain;
pub mod episode;
pub mod lookup;
pub mod percentile;
mod ports;
pub mod realtime;
mod record_port;
mod shell;
pub mod slow;
mod stats;
pub mod wait;

pub use config::{ConfigLoadError, Validated, load_config, parse_config};
pub use domain::{
    DomainError, IOX2_ROOT_DIR, cleanup_domain, domain_config, iceoryx2_root_dir, open_node,
    open_node_as, remove_domain_files, shm_files_of_prefix, validate_prefix,
};
pub use ports::{
    HasHeader, LatestPublisher, LatestSubscriber, PortError, RECORDER_BUFFER, Received, doorbell,
};
pub use record_port::RecordingSubscriber;
pub use shell::{ClockMode, Flow, ServiceArgs, Shell, ShellError, Wake};
pub use stats::LoopStats;

/// The iceoryx2 service flavour of the deployed stack (inter-process, shared memory).
pub type Ipc = iceoryx2::service::ipc::Service;

/// The in-process flavour: every service a thread of one process (`stairdog profile
/// --single-process`), with the same ports and settings.
pub type Local = iceoryx2::service::local::Service;

/// The trait both flavours implement; a service's wiring is generic over it.
pub use iceoryx2::service::Service as Flavour;

/// A doorbell listener (see [`Shell::trigger`]).
pub type Listener<S = Ipc> = iceoryx2::port::listener::Listener<S>;

/// Runs a service's `run` function and turns an error into one line on stderr and exit code 1,
/// so every binary reports failures the same way (`<service>: error: <cause chain>`).
pub fn service_main(name: &str, run: impl FnOnce() -> anyhow::Result<()>) {
    if let Err(e) = run() {
        eprintln!("{name}: error: {e:#}");
        std::process::exit(1);
    }
}
