//! sim process: the MuJoCo robot on four simulated CAN buses. It is the clock of a simulated run:
//! each tick it publishes the motors' reply frames and the IMU sample for tick k, takes the
//! driver's request frames of tick k and advances the physics by 2 ms.
//!
//! - `lockstep`: tick k+1 starts only when the driver's frames of tick k arrived (or a wall-clock
//!   timeout expired, which counts as a deadline miss). Deterministic: same scenario and seed,
//!   same bytes in the truth log.
//! - `realtime`: ticks on wall time (absolute-time 500 Hz), like the robot.

mod record;

use anyhow::{Context, Result};
use can_driver::DriverConfig;
use can_driver::protocol::CanFrame;
use clap::Parser;
use record::{EstimateRecorder, Recorder, TickEstimates, WorldReport};
use robot::RobotParams;
use sd_runtime::clock::{Ticker, now_ns};
use sd_runtime::{ClockMode, LatestSubscriber, ServiceArgs, Shell};
use shm_types::*;
use sim::{Scenario, SimConfig, SimCore, SimModelParams, SimTickOutput, StartPose, Terrain};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use shm_types::counters::sim as counter;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum World {
    Flat,
    Stairs,
    Slope,
}

#[derive(Parser, Debug)]
#[command(about = "stairdog MuJoCo simulator process (stands in for the robot's motors and IMU)")]
struct Args {
    #[command(flatten)]
    shell: ServiceArgs,
    /// World to build (ignored with --scenario).
    #[arg(long, value_enum, default_value_t = World::Flat)]
    world: World,
    /// Scenario file (TOML); overrides --world and its flags.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Stair rise (m).
    #[arg(long, default_value_t = 0.10)]
    rise: f64,
    /// Stair run / tread depth (m).
    #[arg(long, default_value_t = 0.28)]
    run: f64,
    /// Number of steps.
    #[arg(long, default_value_t = 4)]
    steps: u32,
    /// Stairs with --down: length of the top landing between the flights (m).
    #[arg(long, default_value_t = 1.0)]
    landing: f64,
    /// Stairs: add a flight back down after the top landing. Slope: start on the plateau, facing down.
    #[arg(long)]
    down: bool,
    /// Slope angle (deg).
    #[arg(long, default_value_t = 10.0)]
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
    fn record(&mut self, tick: u64, stats: &mut sd_runtime::LoopStats) -> std::io::Result<()> {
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

/// Ground friction without `--friction` on a world that does not draw it.
const DEFAULT_FRICTION: f64 = 0.8;

/// The scenario of the flags. A stairs world is randomised per seed (`sim::stairs`: start x
/// +-0.1 m, yaw +-5 deg, each rise +-0.01 m, friction 0.6-1.0 unless `--friction` is given),
/// from streams of the seed that the noise never uses, so other worlds are unchanged.
fn scenario_from_args(a: &Args) -> Result<Scenario> {
    if let Some(p) = &a.scenario {
        return Scenario::load(p).with_context(|| format!("loading scenario {}", p.display()));
    }
    let stairs_draw = (a.world == World::Stairs).then(|| sim::draw_stairs_world(a.seed));
    let terrain = match a.world {
        World::Flat => Terrain::Flat,
        World::Stairs => Terrain::Stairs {
            start_x_m: 0.8,
            rise_m: a.rise,
            run_m: a.run,
            steps: a.steps,
            width_m: 1.5,
            landing_m: a.landing,
            down: a.down,
            // validate() allows at most half the rise.
            rise_jitter_m: sim::stairs::RISE_JITTER_M.min(0.5 * a.rise),
        },
        World::Slope => Terrain::Slope {
            start_x_m: 0.8,
            angle_deg: a.slope_deg,
            length_m: 3.0,
            width_m: 2.0,
        },
    };
    // `--down` on a slope: start on the plateau facing back down the ramp (walk with vx > 0).
    let start = match (&terrain, a.down) {
        (
            Terrain::Slope {
                start_x_m,
                angle_deg,
                length_m,
                ..
            },
            true,
        ) => StartPose {
            x_m: start_x_m + length_m * angle_deg.to_radians().cos() + 1.0,
            y_m: 0.0,
            yaw_rad: std::f64::consts::PI,
        },
        _ => StartPose {
            x_m: stairs_draw.map_or(0.0, |d| d.start_dx_m),
            y_m: 0.0,
            yaw_rad: stairs_draw.map_or(0.0, |d| d.start_yaw_deg.to_radians()),
        },
    };
    let friction = a
        .friction
        .or(stairs_draw.map(|d| d.friction))
        .unwrap_or(DEFAULT_FRICTION);
    let name = match (a.world, a.down) {
        (World::Slope, true) => "slope_down".to_string(),
        _ => format!("{:?}", a.world).to_lowercase(),
    };
    let s = Scenario {
        name,
        seed: a.seed,
        friction,
        start,
        terrain,
    };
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
    let mut rx_pub = shell.publisher(&topics::SIM_CAN_RX)?;
    let mut imu_pub = shell.publisher(&topics::SIM_IMU)?;
    let mut truth_pub = shell.publisher(&topics::SIM_GROUND_TRUTH)?;
    let mut tx_sub: LatestSubscriber<CanFrameBatchV1> = shell.subscriber(&topics::SIM_CAN_TX)?;
    let tx_doorbell = shell.trigger(&topics::SIM_CAN_TX)?;
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let log_path = args.out.as_ref().map(|d| d.join("truth.csv"));
    let mut recorder = Recorder::new(
        &scenario_name,
        seed,
        args.shell.clock.as_str(),
        args.metrics_after,
        log_path.as_deref(),
    )
    .context("opening the truth log")?
    .with_world(world, stairs_score);
    let mut tap = match &args.out {
        Some(dir) if args.record_estimates => {
            Some(EstimateTap::open(&shell, &dir.join("estimates.csv"))?)
        }
        _ => None,
    };
    let lockstep = args.shell.clock == ClockMode::Lockstep;
    let lockstep_timeout = Duration::from_millis(args.lockstep_timeout_ms);
    let max_ticks = if args.duration > 0.0 {
        (args.duration / TICK_S).round() as u64
    } else {
        u64::MAX
    };

    let mut out = SimTickOutput::default();
    let mut tick: u64 = 0;
    let mut ticker = Ticker::new(Duration::from_nanos(TICK_NS));
    let mut rx_frames: [[CanFrame; MAX_FRAMES_PER_BUS]; NUM_BUSES] =
        [[CanFrame::default(); MAX_FRAMES_PER_BUS]; NUM_BUSES];
    shell.stats.state = ServiceState::Running;
    shell.heartbeat_if_due(true);
    let mut sim_error = None;
    while !shell.shutdown_requested() && tick < max_ticks {
        // 1. Publish tick k: IMU, replies, truth.
        let t_sensor = now_ns();
        let totals = TruthCounters {
            lockstep_timeouts: shell.stats.counters[counter::LOCKSTEP_TIMEOUTS],
            frames_dropped: recorder.summary().frames_dropped,
            frames_corrupted: recorder.summary().frames_corrupted,
        };
        if let Err(e) = publish_tick(
            tick,
            t_sensor,
            &out,
            &totals,
            &mut imu_pub,
            &mut rx_pub,
            &mut truth_pub,
        ) {
            sim_error = Some(e);
            break;
        }
        // 2. Take the driver's frames for tick k.
        let mut rx_len = [0usize; NUM_BUSES];
        let got = if lockstep {
            // The first tick waits as long as it takes: the chain must be complete before time starts.
            let deadline = if tick == 0 {
                None
            } else {
                Some(Instant::now() + lockstep_timeout)
            };
            wait_for_batch(&mut tx_sub, &tx_doorbell, tick, deadline, &shell)
        } else {
            ticker.wait();
            match tx_sub.receive() {
                sd_runtime::Received::New(b) => Some(b),
                _ => None,
            }
        };
        match got {
            Some(batch) => {
                for bus in 0..NUM_BUSES {
                    let n = usize::from(batch.count[bus]).min(MAX_FRAMES_PER_BUS);
                    for (dst, f) in rx_frames[bus].iter_mut().zip(&batch.frames[bus][..n]) {
                        *dst = CanFrame {
                            id: f.id,
                            extended: f.extended == 1,
                            len: f.len,
                            data: f.data,
                        };
                    }
                    rx_len[bus] = n;
                    shell.stats.counters[counter::FRAMES_IN] += n as u64;
                }
            }
            None if lockstep && tick > 0 => shell.stats.counters[counter::LOCKSTEP_TIMEOUTS] += 1,
            None => {}
        }
        // The chain published tick k's estimates before the driver's frames of tick k.
        if let Some(tap) = &mut tap
            && let Err(e) = tap.record(tick, &mut shell.stats)
        {
            sim_error = Some(anyhow::Error::from(e).context("writing the estimates log"));
            break;
        }
        // 3. Physics.
        let t0 = now_ns();
        core.step(
            [
                &rx_frames[0][..rx_len[0]],
                &rx_frames[1][..rx_len[1]],
                &rx_frames[2][..rx_len[2]],
                &rx_frames[3][..rx_len[3]],
            ],
            &mut out,
        );
        shell.stats.record_step(now_ns().saturating_sub(t0));
        tick = out.tick;
        shell.stats.counters[counter::FRAMES_OUT] +=
            out.replies.iter().map(|r| r.len as u64).sum::<u64>();
        shell.stats.counters[counter::SIM_TIME_MS] = (out.sim_time_s * 1e3) as u64;
        if out.bus_stats.iter().any(|b| b.over_budget) {
            shell.stats.counters[counter::BUS_OVER_BUDGET_TICKS] += 1;
        }
        shell.stats.counters[counter::BAD_COMMANDS_TO_MOTORS] += out
            .bus_stats
            .iter()
            .map(|b| u64::from(b.bad_commands))
            .sum::<u64>();
        if let Err(e) = recorder.record(&out) {
            sim_error = Some(anyhow::Error::from(e).context("writing the truth log"));
            break;
        }
        shell.heartbeat_if_due(false);
    }
    recorder.set_lockstep_timeouts(shell.stats.counters[counter::LOCKSTEP_TIMEOUTS]);
    let summary = recorder.finish().context("flushing the truth log")?;
    if let Some(tap) = tap {
        tap.rec.finish().context("flushing the estimates log")?;
    }
    shell.stats.state = ServiceState::Stopping;
    shell.heartbeat_if_due(true);
    if let Some(e) = sim_error {
        return Err(e);
    }
    if let Some(dir) = &args.out {
        let p = dir.join("summary.json");
        std::fs::write(&p, serde_json::to_string_pretty(&summary)? + "\n")
            .with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(())
}

/// Lockstep: waits until the driver's batch of `tick` arrived (or the deadline / shutdown).
fn wait_for_batch(
    sub: &mut LatestSubscriber<CanFrameBatchV1>,
    doorbell: &sd_runtime::Listener,
    tick: u64,
    deadline: Option<Instant>,
    shell: &Shell,
) -> Option<CanFrameBatchV1> {
    loop {
        if let sd_runtime::Received::New(b) = sub.receive()
            && b.header.tick == tick
        {
            return Some(b);
        }
        if shell.shutdown_requested() || deadline.is_some_and(|d| Instant::now() >= d) {
            return None;
        }
        let _ = doorbell.timed_wait(|_| {}, Duration::from_millis(20));
    }
}

/// Run totals carried by the ground-truth topic.
struct TruthCounters {
    lockstep_timeouts: u64,
    frames_dropped: u64,
    frames_corrupted: u64,
}

fn publish_tick(
    tick: u64,
    t_sensor_ns: u64,
    out: &SimTickOutput,
    totals: &TruthCounters,
    imu_pub: &mut sd_runtime::LatestPublisher<ImuSampleV1>,
    rx_pub: &mut sd_runtime::LatestPublisher<CanFrameBatchV1>,
    truth_pub: &mut sd_runtime::LatestPublisher<GroundTruthV1>,
) -> Result<()> {
    let header = Header {
        tick,
        t_sensor_ns,
        ..Header::default()
    };
    let mut imu = ImuSampleV1::zeroed();
    imu.header = header;
    imu.quat_wxyz = if tick == 0 {
        out.truth.base_quat_wxyz
    } else {
        out.imu.quat_wxyz
    };
    imu.gyro_body_rad_s = out.imu.gyro_body_rad_s;
    imu.accel_body_m_s2 = out.imu.accel_body_m_s2;
    imu.sample_seq = out.imu.sample_seq;
    let mut rx = CanFrameBatchV1::zeroed();
    rx.header = header;
    for (bus, r) in out.replies.iter().enumerate() {
        let frames = r.as_slice();
        let n = frames.len().min(MAX_FRAMES_PER_BUS);
        for (i, f) in frames.iter().take(n).enumerate() {
            rx.frames[bus][i] = CanFrameRaw {
                id: f.id,
                len: f.len,
                extended: u8::from(f.extended),
                _pad: [0; 2],
                data: f.data,
            };
        }
        rx.count[bus] = n as u8;
        rx.wire_time_ns[bus] = (out.bus_stats[bus].wire_time_s * 1e9) as u32;
    }
    let t = &out.truth;
    let mut g = GroundTruthV1::zeroed();
    g.header = header;
    g.sim_time_s = out.sim_time_s;
    g.base_p_world_m = t.base_pos_world_m;
    g.base_quat_wxyz = t.base_quat_wxyz;
    g.base_v_world_m_s = t.base_v_world_m_s;
    g.base_omega_body_rad_s = t.base_omega_body_rad_s;
    g.foot_force_world_n = t.foot_force_world_n;
    g.foot_p_world_m = t.foot_pos_world_m;
    g.weight_n = t.weight_n;
    g.ground_under_trunk_z_m = t.ground_under_trunk_z_m;
    g.lockstep_timeouts = totals.lockstep_timeouts;
    g.frames_dropped = totals.frames_dropped;
    g.frames_corrupted = totals.frames_corrupted;
    for leg in 0..NUM_LEGS {
        g.foot_contact[leg] = u8::from(t.foot_contact[leg]);
    }
    g.trunk_contact = u8::from(t.trunk_contact);
    g.thigh_contact_mask = sim::leg_mask(&t.thigh_contact);
    g.shin_contact_mask = sim::leg_mask(&t.shin_contact);
    g.fallen = u8::from(t.fallen());
    // IMU and truth first: the driver is woken by the reply batch and reads the IMU of the same tick.
    imu_pub.publish(imu)?;
    truth_pub.publish(g)?;
    rx_pub.publish(rx)?;
    Ok(())
}
