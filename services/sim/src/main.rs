//! sim process: the MuJoCo robot on four simulated CAN buses, the clock of a simulated run
//! (the loop: `sim::serve`). This file reads the flags, builds the world and keeps the run's
//! records: `truth.csv`, `summary.json` and, with `--record-estimates`, `estimates.csv`.

mod csv_rows;
mod record;
mod row_log;

use anyhow::{Context, Result};
use can_driver::DriverConfig;
use clap::Parser;
use record::{EstimateRecorder, Recorder, TickEstimates, WorldReport};
use robot::RobotParams;
use sd_runtime::{LatestSubscriber, ServiceArgs, Shell};
use shm_types::*;
use sim::serve::{LoopOptions, SimServeError, TickRecords, serve};
use sim::world_flags::{self, WorldFlags, WorldKind};
use sim::{Scenario, SimConfig, SimCore, SimModelParams, SimTickOutput};
use std::path::PathBuf;
use std::time::Duration;

use shm_types::counters::sim as counter;

#[derive(Parser, Debug)]
#[command(about = "stairdog MuJoCo simulator process (stands in for the robot's motors and IMU)")]
struct Args {
    #[command(flatten)]
    shell: ServiceArgs,
    /// World to build (ignored with --scenario).
    #[arg(long, value_enum, default_value_t = WorldKind::Flat)]
    world: WorldKind,
    /// Scenario file (TOML); overrides --world and its flags.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Stair rise (m).
    #[arg(long, default_value_t = world_flags::DEFAULT_RISE_M)]
    rise: f64,
    /// Stair run / tread depth (m).
    #[arg(long, default_value_t = world_flags::DEFAULT_RUN_M)]
    run: f64,
    /// Number of steps.
    #[arg(long, default_value_t = world_flags::DEFAULT_STEPS)]
    steps: u32,
    /// Stairs with --down: length of the top landing between the flights (m).
    #[arg(long, default_value_t = world_flags::DEFAULT_LANDING_M)]
    landing: f64,
    /// Stairs: add a flight back down after the top landing. Slope: start on the plateau, facing down.
    #[arg(long)]
    down: bool,
    /// Slope angle (deg).
    #[arg(long, default_value_t = world_flags::DEFAULT_SLOPE_DEG)]
    slope_deg: f64,
    /// Ground friction coefficient (default: 0.8; a stairs world draws it per seed in [0.6, 1.0]).
    #[arg(long)]
    friction: Option<f64>,
    /// Seed of every random draw (noise; on stairs also the start offset, yaw, friction and rises).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Sim time to run (s); 0 = until stopped.
    #[arg(long, default_value_t = 0.0)]
    duration: f64,
    /// The driver's config file: the motors speak its protocol with its per-motor wire ranges
    /// (the orchestrator passes the driver's; default: the can_driver.toml lookup).
    #[arg(long)]
    driver_config: Option<PathBuf>,
    /// Lockstep: wall-clock wait for the driver's frames before a tick counts as missed (ms).
    #[arg(long, default_value_t = 500)]
    lockstep_timeout_ms: u64,
    /// Output directory: truth.csv (per tick) and summary.json.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Walking metrics (mean speed, drift, max tilt) start at this sim time (s).
    #[arg(long, default_value_t = 4.0)]
    metrics_after: f64,
    /// Fault injection: probability that a frame is dropped on the wire.
    #[arg(long)]
    drop_rate: Option<f64>,
    /// Fault injection: probability that a frame has a flipped bit.
    #[arg(long)]
    corrupt_rate: Option<f64>,
    /// Also write --out DIR/estimates.csv: the estimators' BodyState, ContactState, Terrain and
    /// GaitState of every tick (lockstep guarantees they exist once the tick's CAN frames arrived).
    #[arg(long, requires = "out")]
    record_estimates: bool,
    /// Fault injection at sim time T (repeatable): imu_freeze@T+D, can_drop:BUS@T+D:P,
    /// can_corrupt:BUS@T+D:P, motor_fault:JOINT@T (`shm_types::sim_faults`).
    #[arg(long = "fault")]
    faults: Vec<SimFaultSpec>,
}

/// Observation-only taps on the estimators' topics, for `estimates.csv`.
struct EstimateTap {
    body: LatestSubscriber<BodyStateV1>,
    contact: LatestSubscriber<ContactStateV1>,
    terrain: LatestSubscriber<TerrainEstimateV1>,
    gait: LatestSubscriber<GaitStateV1>,
    rec: EstimateRecorder,
}

impl EstimateTap {
    fn open(shell: &Shell, path: &std::path::Path) -> Result<EstimateTap> {
        Ok(EstimateTap {
            body: shell.subscriber(&topics::BODY_STATE)?,
            contact: shell.subscriber(&topics::CONTACT_STATE)?,
            terrain: shell.subscriber(&topics::TERRAIN)?,
            gait: shell.subscriber(&topics::GAIT_STATE)?,
            rec: EstimateRecorder::new(path)
                .with_context(|| format!("creating {}", path.display()))?,
        })
    }

    /// Records the messages stamped exactly `tick` (older or missing ones are written as absent).
    fn record(&mut self, tick: u64, stats: &mut sd_runtime::LoopStats) -> csv::Result<()> {
        let e = TickEstimates {
            body: self.body.fresh(tick, 0, stats),
            contact: self.contact.fresh(tick, 0, stats),
            terrain: self.terrain.fresh(tick, 0, stats),
            gait: self.gait.fresh(tick, 0, stats),
        };
        self.rec.record(tick, &e)
    }
}

fn main() {
    sd_runtime::service_main("sim", run);
}

/// The scenario of the flags (`sim::world_flags`, shared with `stairdog profile --single-process`).
fn scenario_from_args(a: &Args) -> Result<Scenario> {
    if let Some(p) = &a.scenario {
        return Scenario::load(p).with_context(|| format!("loading scenario {}", p.display()));
    }
    let s = WorldFlags {
        world: a.world,
        rise_m: a.rise,
        run_m: a.run,
        steps: a.steps,
        landing_m: a.landing,
        down: a.down,
        slope_deg: a.slope_deg,
        friction: a.friction,
        seed: a.seed,
    }
    .scenario();
    s.validate().context("world flags")?;
    Ok(s)
}

fn run() -> Result<()> {
    let args = Args::parse();
    let scenario = scenario_from_args(&args)?;
    let robot = RobotParams::load_or_shipped(args.shell.robot_config.as_deref())
        .context("loading the robot parameters")?;
    let config = args.shell.required_config("services/sim/config/sim.toml")?;
    let mut model =
        SimModelParams::load(&config).with_context(|| format!("loading {}", config.display()))?;
    if let Some(r) = args.drop_rate {
        model.bus.drop_rate = r;
    }
    if let Some(r) = args.corrupt_rate {
        model.bus.corrupt_rate = r;
    }
    let driver_config = sd_runtime::lookup::find_config(
        args.driver_config.as_deref(),
        "can_driver.toml",
        &sd_runtime::lookup::source_root().join("services/can_driver/config/sim.toml"),
    )?;
    let driver = DriverConfig::load(&driver_config)
        .context("loading the driver's wire settings (--driver-config)")?;
    let wire = sim::motor_wire(&driver).context("the driver's motor layout")?;
    let (scenario_name, seed) = (scenario.name.clone(), scenario.seed);
    let world = WorldReport {
        start_x_m: scenario.start.x_m,
        start_y_m: scenario.start.y_m,
        start_yaw_deg: scenario.start.yaw_rad.to_degrees(),
        friction: scenario.friction,
        ..WorldReport::default()
    };
    let stairs_score = scenario
        .terrain
        .stair_geometry(seed)
        .map(sim::stairs_score::StairsScore::new);
    let mut core = SimCore::new(SimConfig {
        robot,
        scenario,
        model,
        wire,
    })
    .context("building the simulation")?;
    core.set_faults(sim::faults::SimFaults::new(&args.faults, seed));
    let mut shell = Shell::start(ServiceId::Sim, &args.shell, Duration::from_millis(2))?;
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let log_path = args.out.as_ref().map(|d| d.join("truth.csv"));
    let recorder = Recorder::new(
        &scenario_name,
        seed,
        args.shell.clock.as_str(),
        args.metrics_after,
        log_path.as_deref(),
    )
    .context("opening the truth log")?
    .with_world(world, stairs_score);
    let tap = match &args.out {
        Some(dir) if args.record_estimates => {
            Some(EstimateTap::open(&shell, &dir.join("estimates.csv"))?)
        }
        _ => None,
    };
    let opts = LoopOptions {
        clock: args.shell.clock,
        lockstep_timeout: Duration::from_millis(args.lockstep_timeout_ms),
        max_ticks: if args.duration > 0.0 {
            (args.duration / TICK_S).round() as u64
        } else {
            u64::MAX
        },
    };
    let mut records = ProcessRecords { recorder, tap };
    let served = serve(&mut shell, &mut core, opts, &mut records);
    let ProcessRecords { mut recorder, tap } = records;
    recorder.set_lockstep_timeouts(shell.stats.counters[counter::LOCKSTEP_TIMEOUTS]);
    let mut summary = recorder.finish().context("writing the truth log")?;
    if let Some(tap) = tap {
        summary.log_waits += tap.rec.finish().context("writing the estimates log")?;
    }
    shell.stats.state = ServiceState::Stopping;
    shell.heartbeat_if_due(true);
    served?;
    if let Some(dir) = &args.out {
        let p = dir.join("summary.json");
        std::fs::write(&p, serde_json::to_string_pretty(&summary)? + "\n")
            .with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(())
}

/// The process's records: the truth log and summary, and the estimate tap.
struct ProcessRecords {
    recorder: Recorder,
    tap: Option<EstimateTap>,
}

impl TickRecords for ProcessRecords {
    fn chain_done(
        &mut self,
        tick: u64,
        stats: &mut sd_runtime::LoopStats,
    ) -> Result<(), SimServeError> {
        match &mut self.tap {
            Some(tap) => tap.record(tick, stats).map_err(|e| SimServeError::Record {
                what: "writing the estimates log",
                source: Box::new(e),
            }),
            None => Ok(()),
        }
    }

    fn stepped(&mut self, out: &SimTickOutput) -> Result<(), SimServeError> {
        self.recorder
            .record(out)
            .map_err(|e| SimServeError::Record {
                what: "writing the truth log",
                source: Box::new(e),
            })
    }
}
