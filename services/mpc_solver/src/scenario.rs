//! The benchmark's synthetic closed loop: a trot at 0.5 m/s with stand <-> trot changes, a
//! turning segment, a stair-like pitch reference and pushes, on a plant that is the exact
//! discrete single-rigid-body model. Shared by the in-process benchmark and the live 100 Hz
//! check against the solver process (`stairdog bench-mpc --live`).

// Matrix code indexes several arrays with the same row/column index: kept as index loops.
#![allow(clippy::needless_range_loop)]

use crate::model::{RigidBody, Stage, discretise};
use crate::params::MpcParams;
use crate::problem::MpcProblemInput;

/// xorshift64*: deterministic pushes without a dependency.
struct Rng(u64);
impl Rng {
    fn uniform(&mut self, amp: f64) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        let u = (self.0 >> 11) as f64 / (1u64 << 53) as f64;
        amp * (2.0 * u - 1.0)
    }
}

/// Gait phase: `true` = trotting at solve index `i`. Stand 40 solves, trot 200, repeated.
fn trotting(i: usize) -> bool {
    i % 240 >= 40
}

const TROT_PERIOD: usize = 20;
const TROT_STANCE: usize = 12;
const LEG_OFFSET: [usize; 4] = [0, 10, 10, 0];
const HIP_XY_M: [[f64; 2]; 4] = [
    [0.164, -0.136],
    [0.164, 0.136],
    [-0.164, -0.136],
    [-0.164, 0.136],
];

fn stance(i: usize, leg: usize) -> bool {
    !trotting(i) || (i + LEG_OFFSET[leg]) % TROT_PERIOD < TROT_STANCE
}

/// Request at solve `i` from the state `x`.
fn scenario_request(i: usize, horizon: usize, dt_s: f64, x: &[f64; 12]) -> MpcProblemInput {
    let mut inp = MpcProblemInput::standing(horizon, dt_s, 0.4, *x);
    inp.tick = i as u64;
    let v_des = if trotting(i) { 0.5 } else { 0.0 };
    let yaw_rate = if i % 720 >= 480 && trotting(i) {
        0.3
    } else {
        0.0
    };
    let pitch_ref = -0.05 * ((i / 30) % 4) as f64;
    let (s, c) = x[2].sin_cos();
    for k in 0..horizon {
        let t = (k + 1) as f64 * dt_s;
        let r = &mut inp.x_ref[k];
        *r = [0.0; 12];
        r[1] = pitch_ref;
        r[2] = x[2] + yaw_rate * t;
        r[3] = x[3] + c * v_des * t;
        r[4] = x[4] + s * v_des * t;
        r[5] = 0.25;
        r[8] = yaw_rate;
        r[9] = c * v_des;
        r[10] = s * v_des;
        for leg in 0..4 {
            inp.contact[k][leg] = u8::from(stance(i + k, leg));
        }
    }
    for leg in 0..4 {
        // Time already spent in stance shifts the foot backwards relative to the CoM.
        let in_stance = (i + LEG_OFFSET[leg]) % TROT_PERIOD;
        let t_st = TROT_STANCE as f64 * dt_s;
        let dx = if trotting(i) {
            v_des * (0.5 * t_st - in_stance.min(TROT_STANCE) as f64 * dt_s)
        } else {
            0.0
        };
        let (hx, hy) = (HIP_XY_M[leg][0] + dx, HIP_XY_M[leg][1]);
        inp.r_foot_world_m[leg] = [c * hx - s * hy, s * hx + c * hy, -x[5]];
    }
    inp
}

/// The closed-loop sequence: `request(i)` from the current plant state, then `advance(i, f)`
/// with the forces applied for one MPC step.
pub struct TrotScenario {
    body: RigidBody,
    horizon: usize,
    dt_s: f64,
    rng: Rng,
    plant: Stage,
    x: [f64; 12],
}

impl TrotScenario {
    /// Standing at 0.25 m, at rest; `seed` drives the pushes.
    pub fn new(p: &MpcParams, horizon: usize, dt_s: f64, seed: u64) -> Self {
        let mut x = [0.0; 12];
        x[5] = 0.25;
        Self {
            body: RigidBody::new(p.mass_kg, p.inertia_body_kg_m2),
            horizon,
            dt_s,
            rng: Rng(seed.max(1)),
            plant: Stage::default(),
            x,
        }
    }

    /// Plant state (roll, pitch, yaw, p, omega, v; world frame).
    pub fn state(&self) -> &[f64; 12] {
        &self.x
    }

    /// The request of solve `i` from the current state.
    pub fn request(&self, i: usize) -> MpcProblemInput {
        scenario_request(i, self.horizon, self.dt_s, &self.x)
    }

    /// Apply `forces_world_n` (per leg, ground reaction on the robot) for one step of solve
    /// `i`, then a push every 50 solves.
    pub fn advance(&mut self, i: usize, forces_world_n: &[[f64; 3]; 4]) {
        let inp = self.request(i);
        discretise(
            &self.body,
            self.x[2],
            &inp.r_foot_world_m,
            self.dt_s,
            &mut self.plant,
        );
        let mut u = [0.0; 12];
        for (d, s) in u.iter_mut().zip(forces_world_n.iter().flatten()) {
            *d = *s;
        }
        let (plant, x) = (&self.plant, &self.x);
        let mut next = [0.0; 12];
        for (r, n) in next.iter_mut().enumerate() {
            *n = plant.c[r]
                + (0..12)
                    .map(|j| plant.a[r][j] * x[j] + plant.b[r][j] * u[j])
                    .sum::<f64>();
        }
        self.x = next;
        if i % 50 == 25 {
            for j in 6..9 {
                self.x[j] += self.rng.uniform(0.5);
            }
            for j in 9..12 {
                self.x[j] += self.rng.uniform(0.3);
            }
        }
    }
}
