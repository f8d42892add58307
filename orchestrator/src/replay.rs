//! `stairdog replay FILE.mcap --service NAME`: feeds a recording (`stairdog sim --record`) to
//! one service's pure core offline and says whether its outputs are byte-identical to the
//! recorded ones: a regression check after a change to that core.
//!
//! Each recorded output message is recomputed from the inputs the service could read when it
//! published it: the newest valid message of each input topic published before it (the file's
//! times are the publishers' `t_publish_ns`, one clock for every process), with the service's
//! own freshness rules. The header fields that are timing, not computation (`t_publish_ns`,
//! `compute_ns`) and the port's `seq` are taken from the recorded message; every other byte
//! must match.
//!
//! Services: `estimator` (deterministic and pure).

use anyhow::{Context, Result, bail};
use shm_types::topics;
use shm_types::{
    BodyStateV1, ContactStateV1, GaitStateV1, MessageBytes, SensorFrameV1, TerrainEstimateV1,
    Validate, check_fresh,
};
use std::path::PathBuf;

/// Flags of `stairdog replay`.
#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// The recording (`stairdog sim --record FILE.mcap`).
    pub file: PathBuf,
    /// The service whose core is replayed.
    #[arg(long, value_parser = ["estimator"])]
    pub service: String,
    /// The service's config (default: the shipped one, which `stairdog sim` runs with).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Print one JSON object instead of the readable line.
    #[arg(long)]
    pub json: bool,
}

/// What a replay found.
#[derive(Debug, serde::Serialize)]
pub struct ReplayReport {
    pub service: String,
    /// Recorded outputs recomputed.
    pub outputs: u64,
    pub identical: u64,
    /// Tick of the first output that differs.
    pub first_difference_tick: Option<u64>,
}

/// Runs the replay; an output that differs is an error (exit code 1) after the report.
pub fn run(a: &ReplayArgs) -> Result<()> {
    let bytes = std::fs::read(&a.file).with_context(|| format!("reading {}", a.file.display()))?;
    let r = match a.service.as_str() {
        "estimator" => replay_estimator(&bytes, a.config.clone())?,
        other => bail!("--service {other}: no replay for it"),
    };
    if a.json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        println!(
            "stairdog replay: {} over {}: {} of {} outputs byte-identical{}",
            r.service,
            a.file.display(),
            r.identical,
            r.outputs,
            r.first_difference_tick
                .map_or(String::new(), |t| format!("; first difference at tick {t}"))
        );
    }
    if r.outputs == 0 {
        bail!("the recording holds no output of {}", r.service);
    }
    if r.identical != r.outputs {
        bail!("{} outputs differ", r.outputs - r.identical);
    }
    Ok(())
}

/// The messages of `names` in publication order: (topic index, bytes).
fn messages_of(bytes: &[u8], names: &[&str]) -> Result<Vec<(usize, Vec<u8>)>> {
    let mut v = Vec::new();
    for m in mcap::MessageStream::new(bytes).context("reading the MCAP file")? {
        let m = m.context("reading an MCAP message")?;
        if let Some(i) = names.iter().position(|n| *n == m.channel.topic) {
            v.push((m.log_time, v.len(), i, m.data.into_owned()));
        }
    }
    // Publication time, then file order (stable for equal times).
    v.sort_by_key(|(t, n, _, _)| (*t, *n));
    Ok(v.into_iter().map(|(_, _, i, b)| (i, b)).collect())
}

/// The newest valid message of a topic, as a latest-value subscriber keeps it.
fn keep<T: MessageBytes + Validate>(slot: &mut Option<T>, bytes: &[u8]) -> Result<()> {
    let m = T::from_bytes(bytes).with_context(|| format!("a {} of a wrong size", T::TYPE_NAME))?;
    if m.validate().is_ok() {
        *slot = Some(m);
    }
    Ok(())
}

/// The tick's message if it is fresh by the service's rule.
fn fresh<T: MessageBytes>(slot: &Option<T>, tick: u64, max_age: u64) -> Option<T> {
    slot.filter(|m| check_fresh(m.header().tick, tick, max_age).is_ok())
}

fn replay_estimator(bytes: &[u8], config: Option<PathBuf>) -> Result<ReplayReport> {
    use estimator::wire::{MAX_GAIT_AGE_TICKS, to_input, to_message};
    let config = config.unwrap_or_else(|| {
        PathBuf::from(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../services/estimator/config/estimator.toml"
        ))
    });
    let params = estimator::EstimatorParams::load(&config)
        .with_context(|| format!("loading {}", config.display()))?;
    let robot = robot::RobotParams::load_or_shipped(None).context("loading the robot")?;
    let mut core = estimator::Estimator::new(params, robot).context("building the estimator")?;
    let names = [
        topics::SENSOR_FRAME.name,
        topics::CONTACT_STATE.name,
        topics::TERRAIN.name,
        topics::GAIT_STATE.name,
        topics::BODY_STATE.name,
    ];
    let mut sensor: Option<SensorFrameV1> = None;
    let mut contact: Option<ContactStateV1> = None;
    let mut terrain: Option<TerrainEstimateV1> = None;
    let mut gait: Option<GaitStateV1> = None;
    let mut r = ReplayReport {
        service: "estimator".into(),
        outputs: 0,
        identical: 0,
        first_difference_tick: None,
    };
    for (topic, b) in messages_of(bytes, &names)? {
        match topic {
            0 => keep(&mut sensor, &b)?,
            1 => keep(&mut contact, &b)?,
            2 => keep(&mut terrain, &b)?,
            3 => keep(&mut gait, &b)?,
            _ => {
                let recorded =
                    BodyStateV1::from_bytes(&b).context("a BodyState of a wrong size")?;
                let tick = recorded.header.tick;
                let (Some(c), Some(s)) = (fresh(&contact, tick, 0), fresh(&sensor, tick, 0)) else {
                    bail!(
                        "tick {tick}: the recording lacks the contact state or sensor frame the output came from"
                    );
                };
                let t = fresh(&terrain, tick, 0);
                let g = fresh(&gait, tick, MAX_GAIT_AGE_TICKS);
                let mut out = to_message(
                    core.step(&to_input(&s, &c, t.as_ref(), g.as_ref())),
                    &s.header,
                );
                out.header.seq = recorded.header.seq;
                out.header.t_publish_ns = recorded.header.t_publish_ns;
                out.header.compute_ns = recorded.header.compute_ns;
                r.outputs += 1;
                if out.as_bytes() == recorded.as_bytes() {
                    r.identical += 1;
                } else if r.first_difference_tick.is_none() {
                    r.first_difference_tick = Some(tick);
                }
            }
        }
    }
    Ok(r)
}
