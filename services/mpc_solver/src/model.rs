//! Single-rigid-body model (MIT convex MPC), yaw-linearised, and its exact discretisation.
//!
//! State (13): roll, pitch, yaw, p_world, omega_world, v_world, and a gravity state fixed at -g.
//! The solver carries only the first 12 and folds the gravity state into an affine term `c`.
//! The augmented matrix M = [[A, B], [0, 0]] of this model is nilpotent (M^3 = 0: Theta <- omega
//! <- u and p <- v <- (u, g) are the longest chains), so exp(M dt) = I + M dt + M^2 dt^2 / 2
//! exactly; `discretise` evaluates that closed form, `discretise_expm` the general matrix
//! exponential (used by tests to check it).

// Matrix code indexes several arrays with the same row/column index: kept as index loops.
#![allow(clippy::needless_range_loop)]

use faer::Mat;
use faer::linalg::solvers::Solve;

/// Carried state dimension (without the gravity state).
pub const NX: usize = 12;
/// Augmented state dimension (with the gravity state).
pub const NX_AUG: usize = 13;
/// Inputs: 3 force components for each of 4 feet.
pub const NU: usize = 12;
/// Gravity magnitude, world z up.
pub const GRAVITY_M_S2: f64 = 9.81;

/// Mass properties of the lumped body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBody {
    /// Mass.
    pub mass_kg: f64,
    /// Inverse principal inertia, body frame.
    pub inertia_body_inv: [f64; 3],
}

impl RigidBody {
    /// From mass and principal inertia (both validated > 0 by `MpcParams::validate`).
    pub fn new(mass_kg: f64, inertia_body_kg_m2: [f64; 3]) -> Self {
        Self {
            mass_kg,
            inertia_body_inv: inertia_body_kg_m2.map(|v| 1.0 / v),
        }
    }
}

/// One discrete step: x_{k+1} = a x_k + b u_k + c (12 states, 12 force inputs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stage {
    /// State transition.
    pub a: [[f64; NX]; NX],
    /// Input matrix; columns 3f..3f+3 belong to foot f.
    pub b: [[f64; NU]; NX],
    /// Gravity contribution.
    pub c: [f64; NX],
}

impl Default for Stage {
    fn default() -> Self {
        Self {
            a: [[0.0; NX]; NX],
            b: [[0.0; NU]; NX],
            c: [0.0; NX],
        }
    }
}

/// Rz(yaw)^T: maps world angular velocity to Euler-angle rates, linearised in roll and pitch.
fn rz_transpose(yaw_rad: f64) -> [[f64; 3]; 3] {
    let (s, c) = yaw_rad.sin_cos();
    [[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]
}

fn mat3_mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut out = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            out[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    out
}

/// World inverse inertia Rz diag(I^-1) Rz^T (roll/pitch neglected, as in the MIT model).
fn inertia_world_inv(body: &RigidBody, yaw_rad: f64) -> [[f64; 3]; 3] {
    let rt = rz_transpose(yaw_rad);
    let mut out = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            out[i][j] = (0..3)
                .map(|k| rt[k][i] * body.inertia_body_inv[k] * rt[k][j])
                .sum();
        }
    }
    out
}

fn skew(r: &[f64; 3]) -> [[f64; 3]; 3] {
    [[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]]
}

/// Per-foot angular input block I_world^-1 [r]x.
fn angular_blocks(body: &RigidBody, yaw_rad: f64, r_foot: &[[f64; 3]; 4]) -> [[[f64; 3]; 3]; 4] {
    let iw = inertia_world_inv(body, yaw_rad);
    r_foot.map(|r| mat3_mul(&iw, &skew(&r)))
}

/// Continuous 13-state model (A 13x13, B 13x12) with the gravity state at index 12 (value -g).
pub fn continuous(
    body: &RigidBody,
    yaw_rad: f64,
    r_foot: &[[f64; 3]; 4],
) -> ([[f64; NX_AUG]; NX_AUG], [[f64; NU]; NX_AUG]) {
    let mut a = [[0.0; NX_AUG]; NX_AUG];
    let mut b = [[0.0; NU]; NX_AUG];
    let rt = rz_transpose(yaw_rad);
    for i in 0..3 {
        for j in 0..3 {
            a[i][6 + j] = rt[i][j];
        }
        a[3 + i][9 + i] = 1.0;
    }
    a[11][12] = 1.0;
    let bw = angular_blocks(body, yaw_rad, r_foot);
    for (f, blk) in bw.iter().enumerate() {
        for i in 0..3 {
            for j in 0..3 {
                b[6 + i][3 * f + j] = blk[i][j];
            }
            b[9 + i][3 * f + i] = 1.0 / body.mass_kg;
        }
    }
    (a, b)
}

/// Exact zero-order-hold discretisation by the closed form exp(M dt) = I + M dt + M^2 dt^2/2.
/// Writes into `stage` (no allocation; ~100 flops per foot).
pub fn discretise(
    body: &RigidBody,
    yaw_rad: f64,
    r_foot: &[[f64; 3]; 4],
    dt_s: f64,
    stage: &mut Stage,
) {
    let rt = rz_transpose(yaw_rad);
    let half_dt2 = 0.5 * dt_s * dt_s;
    *stage = Stage::default();
    for i in 0..NX {
        stage.a[i][i] = 1.0;
    }
    for i in 0..3 {
        for j in 0..3 {
            stage.a[i][6 + j] = rt[i][j] * dt_s;
        }
        stage.a[3 + i][9 + i] = dt_s;
    }
    let bw = angular_blocks(body, yaw_rad, r_foot);
    let inv_m = 1.0 / body.mass_kg;
    for (f, blk) in bw.iter().enumerate() {
        let theta_blk = mat3_mul(&rt, blk);
        for i in 0..3 {
            for j in 0..3 {
                stage.b[i][3 * f + j] = theta_blk[i][j] * half_dt2;
                stage.b[6 + i][3 * f + j] = blk[i][j] * dt_s;
            }
            stage.b[3 + i][3 * f + i] = inv_m * half_dt2;
            stage.b[9 + i][3 * f + i] = inv_m * dt_s;
        }
    }
    stage.c[5] = -GRAVITY_M_S2 * half_dt2;
    stage.c[11] = -GRAVITY_M_S2 * dt_s;
}

/// Padé-13 coefficients (Higham 2005, "The scaling and squaring method ... revisited").
const PADE13: [f64; 14] = [
    64764752532480000.0,
    32382376266240000.0,
    7771770303897600.0,
    1187353796428800.0,
    129060195264000.0,
    10559470521600.0,
    670442572800.0,
    33522128640.0,
    1323241920.0,
    40840800.0,
    960960.0,
    16380.0,
    182.0,
    1.0,
];
const THETA13: f64 = 5.371920351148152;

fn norm1(a: &Mat<f64>) -> f64 {
    (0..a.ncols())
        .map(|j| (0..a.nrows()).map(|i| a[(i, j)].abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

fn lin_comb(terms: &[(f64, &Mat<f64>)], n: usize) -> Mat<f64> {
    Mat::from_fn(n, n, |i, j| terms.iter().map(|(c, m)| c * m[(i, j)]).sum())
}

/// General matrix exponential: scaling and squaring with a [13/13] Padé approximant (faer).
/// Allocates; for checks and offline use, not the solve path.
pub fn expm(a: &Mat<f64>) -> Mat<f64> {
    let n = a.nrows();
    let nrm = norm1(a);
    let s = if nrm > THETA13 {
        (nrm / THETA13).log2().ceil().max(0.0) as i32
    } else {
        0
    };
    let scale = 0.5f64.powi(s);
    let a1 = Mat::from_fn(n, n, |i, j| a[(i, j)] * scale);
    let ident = Mat::<f64>::identity(n, n);
    let a2 = &a1 * &a1;
    let a4 = &a2 * &a2;
    let a6 = &a4 * &a2;
    let b = &PADE13;
    let u_inner = &a6 * &lin_comb(&[(b[13], &a6), (b[11], &a4), (b[9], &a2)], n);
    let u_sum = lin_comb(
        &[
            (1.0, &u_inner),
            (b[7], &a6),
            (b[5], &a4),
            (b[3], &a2),
            (b[1], &ident),
        ],
        n,
    );
    let u = &a1 * &u_sum;
    let v_inner = &a6 * &lin_comb(&[(b[12], &a6), (b[10], &a4), (b[8], &a2)], n);
    let v = lin_comb(
        &[
            (1.0, &v_inner),
            (b[6], &a6),
            (b[4], &a4),
            (b[2], &a2),
            (b[0], &ident),
        ],
        n,
    );
    let lhs = &v - &u;
    let rhs = &v + &u;
    let mut r = lhs.partial_piv_lu().solve(&rhs);
    for _ in 0..s {
        r = &r * &r;
    }
    r
}

/// Discretisation by the general exponential of the augmented [[A, B], [0, 0]] dt (25x25).
pub fn discretise_expm(body: &RigidBody, yaw_rad: f64, r_foot: &[[f64; 3]; 4], dt_s: f64) -> Stage {
    let (a, b) = continuous(body, yaw_rad, r_foot);
    let n = NX_AUG + NU;
    let m = Mat::from_fn(n, n, |i, j| {
        if i >= NX_AUG {
            0.0
        } else if j < NX_AUG {
            a[i][j] * dt_s
        } else {
            b[i][j - NX_AUG] * dt_s
        }
    });
    let e = expm(&m);
    let mut st = Stage::default();
    for i in 0..NX {
        for j in 0..NX {
            st.a[i][j] = e[(i, j)];
        }
        for j in 0..NU {
            st.b[i][j] = e[(i, NX_AUG + j)];
        }
        st.c[i] = e[(i, NX)] * -GRAVITY_M_S2;
    }
    st
}
