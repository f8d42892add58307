//! The operator command of a run. The supervisor publishes it at 10 Hz (the deployment's
//! `[operator]` at first) and adopts a new one from `stairdog command` (topic
//! `stairdog/operator_request`, `command.rs`) when it is well formed and within the robot's
//! range: the planner's own `[command_limits]`, the check the planner applies too (it keeps the
//! previous command on a refusal, which would leave `stairdog command` believing it was obeyed).

use crate::deploy::Deployment;
use anyhow::{Context, Result};
use gait_planner::params::CommandLimits;
use sd_runtime::{Ipc, LatestPublisher, LatestSubscriber, Received};
use shm_types::{GaitId, OperatorCommandV1, OperatorMode, Zeroed, topics};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Re-publishing period: iceoryx2 hands a late subscriber (a restarted planner) the history
/// sample only when the publisher next sends, so a one-shot command could go unseen.
pub const REFRESH: Duration = Duration::from_millis(100);

/// The robot's command range and the planner config it came from.
#[derive(Debug, Clone)]
pub struct Limits {
    pub limits: CommandLimits,
    pub planner_config: PathBuf,
}

impl Limits {
    /// Why `c` is refused (the first value outside the range), or `None`.
    pub fn refusal(&self, c: &OperatorCommandV1) -> Option<String> {
        // The planner's own reading of the wire command, so both judge the same values.
        let cmd = gait_planner::serve::operator_input(c);
        self.limits.violation(&cmd).map(|v| {
            format!(
                "{v} ([command_limits] of {})",
                self.planner_config.display()
            )
        })
    }

    /// The limits of the planner config at `path`.
    pub fn load(path: PathBuf) -> Result<Limits> {
        let params = gait_planner::PlannerParams::load(&path)
            .with_context(|| format!("loading the planner limits from {}", path.display()))?;
        Ok(Limits {
            limits: params.command_limits,
            planner_config: path,
        })
    }
}

/// The operator command of the deployment file.
pub fn from_deployment(d: &Deployment) -> OperatorCommandV1 {
    let o = &d.operator;
    let mut c = OperatorCommandV1::zeroed();
    c.mode = d.operator_mode().as_u8();
    c.vx_m_s = o.vx_m_s;
    c.vy_m_s = o.vy_m_s;
    c.wz_rad_s = o.wz_rad_s;
    c.body_height_m = o.body_height_m;
    c.step_height_m = o.step_height_m;
    c.walk_gait = d.walk_gait().unwrap_or(GaitId::Trot).as_u8();
    c
}

/// One line: "walk (trot), vx 0.30 m/s, vy 0.00 m/s, wz 0.00 rad/s, height 0.25 m, step 0.05 m".
pub fn describe(c: &OperatorCommandV1) -> String {
    let mode = OperatorMode::try_from(c.mode).map_or("?", OperatorMode::config_name);
    let gait = GaitId::try_from(c.walk_gait).map_or("?", gait_name);
    format!(
        "{mode} ({gait}), vx {:.2} m/s, vy {:.2} m/s, wz {:.2} rad/s, height {:.3} m, step {:.3} m",
        c.vx_m_s, c.vy_m_s, c.wz_rad_s, c.body_height_m, c.step_height_m
    )
}

/// The same command, headers aside.
pub fn same_command(a: &OperatorCommandV1, b: &OperatorCommandV1) -> bool {
    (a.mode, a.walk_gait) == (b.mode, b.walk_gait)
        && [
            a.vx_m_s,
            a.vy_m_s,
            a.wz_rad_s,
            a.body_height_m,
            a.step_height_m,
        ] == [
            b.vx_m_s,
            b.vy_m_s,
            b.wz_rad_s,
            b.body_height_m,
            b.step_height_m,
        ]
}

/// The walking gaits an operator may choose, with their names in configuration files and on
/// the command line.
const WALK_GAITS: [(GaitId, &str); 2] = [(GaitId::Trot, "trot"), (GaitId::SlowTrot, "slow_trot")];

/// The gait's name in configuration files and on the command line.
pub fn gait_name(g: GaitId) -> &'static str {
    WALK_GAITS
        .iter()
        .find(|(id, _)| *id == g)
        .map_or_else(|| g.as_str(), |(_, name)| name)
}

/// The walking gait named `name` (`trot`, `slow_trot`), `None` for anything else.
pub fn walk_gait_named(name: &str) -> Option<GaitId> {
    WALK_GAITS
        .iter()
        .find(|(_, n)| *n == name)
        .map(|(id, _)| *id)
}

/// What a poll of the request topic found.
#[derive(Debug, Clone)]
pub enum Request {
    Nothing,
    /// Adopted and published.
    Adopted(OperatorCommandV1),
    /// Not adopted, and why.
    Refused(String),
}

/// The supervisor's side: the command topic's publisher and the request topic's subscriber.
pub struct OperatorDesk {
    publisher: LatestPublisher<OperatorCommandV1>,
    requests: LatestSubscriber<OperatorCommandV1>,
    current: OperatorCommandV1,
    limits: Option<Limits>,
    last_publish: Option<Instant>,
}

impl OperatorDesk {
    /// Opens both topics; the first command is the deployment's.
    pub fn new(node: &iceoryx2::node::Node<Ipc>, d: &Deployment) -> Result<Self> {
        Ok(OperatorDesk {
            publisher: LatestPublisher::new(node, &topics::OPERATOR_COMMAND)?,
            requests: LatestSubscriber::new(node, &topics::OPERATOR_REQUEST)?,
            current: from_deployment(d),
            limits: d.planner_config().map(Limits::load).transpose()?,
            last_publish: None,
        })
    }

    /// The command in force.
    pub fn current(&self) -> OperatorCommandV1 {
        self.current
    }

    /// Publishes the command in force now.
    pub fn publish(&mut self) -> Result<()> {
        self.publish_message(self.current)
    }

    /// Publishes `c` once (a poisoned command of a `nan:` fault); the command in force follows
    /// at the next refresh.
    pub fn publish_message(&mut self, c: OperatorCommandV1) -> Result<()> {
        self.last_publish = Some(Instant::now());
        self.publisher.publish(c)?;
        Ok(())
    }

    /// Re-publishes the command in force when `REFRESH` has passed.
    pub fn refresh(&mut self) {
        if self.last_publish.is_none_or(|t| t.elapsed() >= REFRESH) {
            let _ = self.publish();
        }
    }

    /// Takes a request from `stairdog command`, if one came.
    pub fn poll_request(&mut self) -> Request {
        let c = match self.requests.receive() {
            Received::Nothing => return Request::Nothing,
            Received::Rejected(e) => return Request::Refused(format!("malformed: {e}")),
            Received::New(c) => c,
        };
        if let Some(why) = self.limits.as_ref().and_then(|l| l.refusal(&c)) {
            return Request::Refused(why);
        }
        self.current = c;
        // The command's source time is when the operator sent it: `stairdog command` knows its
        // request was adopted (not only matched by the command already in force).
        self.current.header = shm_types::Header {
            t_sensor_ns: c.header.t_publish_ns,
            ..shm_types::Header::default()
        };
        let _ = self.publish();
        Request::Adopted(self.current)
    }
}
