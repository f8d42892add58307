//! mpc_solver's wiring: its topics and the trigger loop around [`MpcSolver::solve`], generic over
//! the iceoryx2 flavour so that the process (`main.rs`, over `Ipc`) and the single-process
//! pipeline (`stairdog profile --single-process`, over `Local`) run the same code.

use crate::wire::input_from_request;
use crate::{MpcOutput, MpcProblemInput, MpcSolver, MpcStatus};
use sd_runtime::{Flavour, Flow, Received, Shell, ShellError, Wake, clock::now_ns};
use shm_types::counters::mpc as counter;
use shm_types::{MpcRequestV1, MpcSolutionV1, MpcStatusCode, Zeroed, topics};
use std::time::Duration;

/// Budget: the solve must fit in the MPC period (5 ticks at 100 Hz is the tightest we run).
pub const BUDGET: Duration = Duration::from_millis(10);

/// Answers every MpcRequest with an MpcSolution until shutdown; a failed or rejected solve is
/// published as a status.
pub fn serve<S: Flavour>(shell: &mut Shell<S>, solver: &mut MpcSolver) -> Result<(), ShellError> {
    let mut requests = shell.subscriber(&topics::MPC_REQUEST)?;
    let mut solutions = shell.publisher(&topics::MPC_SOLUTION)?;
    let trigger = shell.trigger(&topics::MPC_REQUEST)?;
    let mut input = MpcProblemInput::standing(10, 0.03, 0.4, [0.0; 12]);
    let mut output = MpcOutput::default();
    let mut last_seq = 0u64;
    shell.run(&trigger, Duration::from_millis(100), |wake, stats| {
        if wake != Wake::Input {
            return Ok(Flow::Continue);
        }
        let req = match requests.receive() {
            Received::New(r) => r,
            Received::Nothing => return Ok(Flow::Continue),
            Received::Rejected(_) => {
                stats.rejected_inputs += 1;
                stats.counters[counter::REJECTED_REQUESTS] += 1;
                return Ok(Flow::Continue);
            }
        };
        // A restarted planner begins again at seq 1: only a forward jump counts as skipped.
        if last_seq != 0 && req.header.seq > last_seq + 1 {
            stats.counters[counter::SKIPPED_REQUESTS] += req.header.seq - last_seq - 1;
        }
        last_seq = req.header.seq;
        stats.slow_step(req.header.tick);
        input_from_request(&req, &mut input);
        let t0 = now_ns();
        let status = solver.solve(&input, &mut output);
        let solve_us = now_ns().saturating_sub(t0) as f64 / 1e3;
        stats.counters[counter::SOLVES] += 1;
        stats.counters[counter::LAST_ITERATIONS] = u64::from(output.iterations);
        if !status.is_usable() {
            stats.counters[counter::UNUSABLE] += 1;
        }
        let msg = to_solution(&req, &output, status, solve_us);
        solutions.publish(msg)?;
        Ok(Flow::Continue)
    })
}

fn to_solution(
    req: &MpcRequestV1,
    out: &MpcOutput,
    status: MpcStatus,
    solve_us: f64,
) -> MpcSolutionV1 {
    let mut m = MpcSolutionV1::zeroed();
    m.header.tick = req.header.tick;
    m.header.t_sensor_ns = req.header.t_sensor_ns;
    m.request_seq = req.header.seq;
    m.status = match status {
        MpcStatus::Solved => MpcStatusCode::Solved,
        MpcStatus::AlmostSolved => MpcStatusCode::AlmostSolved,
        MpcStatus::MaxIterations => MpcStatusCode::MaxIterations,
        MpcStatus::Failed => MpcStatusCode::Failed,
        MpcStatus::RejectedInput(_) => MpcStatusCode::RejectedInput,
    }
    .as_u8();
    if status.is_usable() {
        m.forces_world_n = out.forces_world_n;
        m.predicted_x = out.predicted_x;
    }
    m.iterations = out.iterations;
    m.horizon = req.horizon;
    m.solve_time_us = solve_us;
    m
}
