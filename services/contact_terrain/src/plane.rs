//! Support-plane estimate z = a + b x + c y (SPEC 2.2) and the attitude it asks for.
//!
//! The least-squares fit is done on coordinates centred on the feet's mean: then a = z_mean -
//! [b c].[x_mean y_mean] and the slope g = [b c] solves M g = r with M the 2x2 scatter matrix.
//! M is split by its eigenvectors; a direction whose eigenvalue is below `min_spread_m^2`
//! (collinear feet, a single foot) is undetermined and KEEPS THE PREVIOUS filtered slope along it
//! (zero before the first estimate). With full rank this is exactly pinv(W) z_f.

/// Plane coefficients [a, b, c] of z = a + b x + c y.
pub type PlaneCoeffs = [f64; 3];

/// Fits a plane through `points` (world x, y, z); `prev_slope` fills undetermined directions.
/// Returns None when there is no point.
pub fn fit_plane(
    points: &[[f64; 3]],
    prev_slope: [f64; 2],
    min_spread_m: f64,
) -> Option<PlaneCoeffs> {
    if points.is_empty() {
        return None;
    }
    let n = points.len() as f64;
    let mut mean = [0.0; 3];
    for p in points {
        for k in 0..3 {
            mean[k] += p[k] / n;
        }
    }
    let (mut sxx, mut sxy, mut syy, mut rx, mut ry) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for p in points {
        let (dx, dy, dz) = (p[0] - mean[0], p[1] - mean[1], p[2] - mean[2]);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
        rx += dx * dz;
        ry += dy * dz;
    }
    // Symmetric 2x2 eigen decomposition in closed form.
    let m = 0.5 * (sxx + syy);
    let d = (0.25 * (sxx - syy) * (sxx - syy) + sxy * sxy).sqrt();
    let (l1, l2) = (m + d, m - d);
    let u1 = if sxy.abs() > 1e-15 {
        let (vx, vy) = (l1 - syy, sxy);
        let norm = (vx * vx + vy * vy).sqrt();
        [vx / norm, vy / norm]
    } else if sxx >= syy {
        [1.0, 0.0]
    } else {
        [0.0, 1.0]
    };
    let u2 = [-u1[1], u1[0]];
    let tol = min_spread_m * min_spread_m;
    let mut g = [0.0; 2];
    for (u, l) in [(u1, l1), (u2, l2)] {
        let coef = if l > tol {
            (u[0] * rx + u[1] * ry) / l
        } else {
            u[0] * prev_slope[0] + u[1] * prev_slope[1]
        };
        g[0] += coef * u[0];
        g[1] += coef * u[1];
    }
    let a = mean[2] - g[0] * mean[0] - g[1] * mean[1];
    Some([a, g[0], g[1]])
}

/// Unit normal of the plane, pointing up: normalize([-b, -c, 1]).
pub fn plane_normal(coeffs: PlaneCoeffs) -> [f64; 3] {
    let (b, c) = (coeffs[1], coeffs[2]);
    let norm = (b * b + c * c + 1.0).sqrt();
    [-b / norm, -c / norm, 1.0 / norm]
}

/// Desired (roll, pitch) so that the body z axis of R = Rz(yaw) Ry(pitch) Rx(roll) is `normal`.
///
/// SPEC 2.2: xi = pinv(Y) n with Y = [[c, s, 0], [s, -c, 0], [0, 0, 1]]; Y is orthogonal and
/// symmetric, so pinv(Y) = Y. roll = asin(xi_2), pitch = atan(xi_1 / xi_3) (atan2 here; xi_3 =
/// cos(roll) cos(pitch) > 0 for an upward normal). Checked against rotation matrices in the
/// tests: the seed's formula is correct for the ZYX convention (pitch > 0 = nose down).
pub fn desired_roll_pitch(normal: [f64; 3], yaw_rad: f64) -> (f64, f64) {
    let (s, c) = yaw_rad.sin_cos();
    let xi = [
        c * normal[0] + s * normal[1],
        s * normal[0] - c * normal[1],
        normal[2],
    ];
    let roll = xi[1].clamp(-1.0, 1.0).asin();
    let pitch = xi[0].atan2(xi[2]);
    (roll, pitch)
}

/// Angle between the plane and the horizontal.
pub fn slope_rad(coeffs: PlaneCoeffs) -> f64 {
    (coeffs[1] * coeffs[1] + coeffs[2] * coeffs[2])
        .sqrt()
        .atan()
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Vector3};

    fn on_plane(coeffs: PlaneCoeffs, x: f64, y: f64) -> [f64; 3] {
        [x, y, coeffs[0] + coeffs[1] * x + coeffs[2] * y]
    }

    fn feet(coeffs: PlaneCoeffs) -> [[f64; 3]; 4] {
        [
            on_plane(coeffs, 0.41, -0.13),
            on_plane(coeffs, 0.39, 0.15),
            on_plane(coeffs, 0.07, -0.14),
            on_plane(coeffs, 0.05, 0.12),
        ]
    }

    fn close(a: PlaneCoeffs, b: PlaneCoeffs, tol: f64) -> bool {
        a.iter().zip(b.iter()).all(|(x, y)| (x - y).abs() < tol)
    }

    #[test]
    fn four_and_three_feet_recover_an_exact_plane() {
        let truth = [0.13, 0.35, -0.2];
        let pts = feet(truth);
        let fit = fit_plane(&pts, [0.0, 0.0], 0.02).unwrap();
        assert!(close(fit, truth, 1e-12), "{fit:?}");
        let fit3 = fit_plane(&pts[..3], [9.0, 9.0], 0.02).unwrap();
        assert!(close(fit3, truth, 1e-12), "{fit3:?}");
    }

    #[test]
    fn four_noisy_feet_give_the_least_squares_solution() {
        // Residual of the LS fit must be orthogonal to the columns of W = [1 x y].
        let mut pts = feet([0.0, 0.1, 0.05]);
        pts[0][2] += 0.01;
        pts[3][2] -= 0.004;
        let f = fit_plane(&pts, [0.0, 0.0], 0.02).unwrap();
        let mut dots = [0.0; 3];
        for p in &pts {
            let r = p[2] - (f[0] + f[1] * p[0] + f[2] * p[1]);
            dots[0] += r;
            dots[1] += r * p[0];
            dots[2] += r * p[1];
        }
        assert!(dots.iter().all(|d| d.abs() < 1e-14), "{dots:?}");
    }

    #[test]
    fn collinear_feet_keep_the_slope_along_the_line_and_the_previous_across() {
        // Two diagonal stance feet (a trot pair) on z = 0.02 + 0.3 x + 0.1 y.
        let truth = [0.02, 0.3, 0.1];
        let pts = [on_plane(truth, 0.2, -0.1), on_plane(truth, -0.2, 0.1)];
        let dir = [2.0 / 5f64.sqrt(), -1.0 / 5f64.sqrt()]; // unit (2,-1)/sqrt5
        let slope_along = |g: [f64; 2]| g[0] * dir[0] + g[1] * dir[1];
        let across = [-dir[1], dir[0]];
        let slope_across = |g: [f64; 2]| g[0] * across[0] + g[1] * across[1];
        // No previous estimate: zero across the line.
        let f = fit_plane(&pts, [0.0, 0.0], 0.02).unwrap();
        let g = [f[1], f[2]];
        assert!((slope_along(g) - slope_along([truth[1], truth[2]])).abs() < 1e-12);
        assert!(slope_across(g).abs() < 1e-12);
        // Both feet still lie on the fitted plane.
        for p in &pts {
            assert!((f[0] + f[1] * p[0] + f[2] * p[1] - p[2]).abs() < 1e-12);
        }
        // With the previous (true) slope, the full plane is recovered.
        let f = fit_plane(&pts, [truth[1], truth[2]], 0.02).unwrap();
        assert!(close(f, truth, 1e-12), "{f:?}");
        // Four collinear feet behave the same and stay finite.
        let pts4 = [
            pts[0],
            pts[1],
            on_plane(truth, 0.0, 0.0),
            on_plane(truth, 0.1, -0.05),
        ];
        let f = fit_plane(&pts4, [0.0, 0.0], 0.02).unwrap();
        assert!(f.iter().all(|v| v.is_finite()));
        assert!(slope_across([f[1], f[2]]).abs() < 1e-9);
        assert!(fit_plane(&[], [0.0, 0.0], 0.02).is_none());
    }

    #[test]
    fn roll_pitch_from_normal_match_rotation_matrices() {
        for &(roll, pitch, yaw) in &[
            (0.0, 0.0, 0.0),
            (0.1, -0.2, 0.0),
            (-0.25, 0.3, 0.7),
            (0.3, 0.15, -2.5),
            (-0.05, -0.4, 3.0),
        ] {
            let r = Rotation3::from_euler_angles(roll, pitch, yaw); // = Rz(yaw) Ry(pitch) Rx(roll)
            let n: Vector3<f64> = r * Vector3::z();
            let coeffs = [0.0, -n.x / n.z, -n.y / n.z];
            let nn = plane_normal(coeffs);
            assert!((Vector3::from(nn) - n).norm() < 1e-12);
            let (r_hat, p_hat) = desired_roll_pitch(nn, yaw);
            assert!((r_hat - roll).abs() < 1e-12, "roll {r_hat} vs {roll}");
            assert!((p_hat - pitch).abs() < 1e-12, "pitch {p_hat} vs {pitch}");
        }
        // Uphill ahead (b > 0) needs nose up = negative pitch in ZYX.
        let (_, p) = desired_roll_pitch(plane_normal([0.0, 0.5, 0.0]), 0.0);
        assert!((p + 0.5f64.atan()).abs() < 1e-12);
        assert!((slope_rad([0.0, 0.3, 0.4]) - 0.5f64.atan()).abs() < 1e-12);
    }
}
