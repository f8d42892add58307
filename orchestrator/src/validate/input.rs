//! Reading the simulator's `truth.csv` and `estimates.csv` (the columns scoring uses; a missing
//! column is an error that names it).

use super::{EstBody, EstContact, EstRow, TruthRow};
use anyhow::{Context, Result, bail};
use std::collections::HashMap;
use std::path::Path;

/// Column name -> index, and the rows (unparsable fields as NaN).
type Table = (HashMap<String, usize>, Vec<Vec<f64>>);

fn read_table(path: &Path) -> Result<Table> {
    let mut csv =
        csv::Reader::from_path(path).with_context(|| format!("reading {}", path.display()))?;
    let cols = csv
        .headers()
        .with_context(|| format!("{}: no header line", path.display()))?
        .iter()
        .enumerate()
        .map(|(i, c)| (c.to_owned(), i))
        .collect();
    let rows = csv
        .records()
        .map(|r| {
            let r = r.with_context(|| format!("reading {}", path.display()))?;
            Ok(r.iter().map(|v| v.parse().unwrap_or(f64::NAN)).collect())
        })
        .collect::<Result<_>>()?;
    Ok((cols, rows))
}

/// Column accessor that names the missing column.
fn col(cols: &HashMap<String, usize>, name: &str, path: &Path) -> Result<usize> {
    cols.get(name)
        .copied()
        .with_context(|| format!("{}: no column {name}", path.display()))
}

const LEGS: [&str; 4] = ["fr", "fl", "rr", "rl"];

/// Reads truth.csv.
pub fn read_truth(path: &Path) -> Result<Vec<TruthRow>> {
    let (cols, rows) = read_table(path)?;
    let c = |n: &str| col(&cols, n, path);
    let base = [
        c("tick")?,
        c("x_m")?,
        c("y_m")?,
        c("z_m")?,
        c("roll_rad")?,
        c("pitch_rad")?,
        c("yaw_rad")?,
    ];
    let v = [c("vx_m_s")?, c("vy_m_s")?, c("vz_m_s")?];
    let fallen = c("fallen")?;
    let mut fz = [0usize; 4];
    let mut foot = [[0usize; 3]; 4];
    for (leg, name) in LEGS.iter().enumerate() {
        fz[leg] = c(&format!("fz_{name}_n"))?;
        for (k, axis) in ["x", "y", "z"].iter().enumerate() {
            foot[leg][k] = c(&format!("foot_{axis}_{name}_m"))?;
        }
    }
    let g = |r: &Vec<f64>, i: usize| r.get(i).copied().unwrap_or(f64::NAN);
    rows.iter()
        .enumerate()
        .map(|(n, r)| {
            // A fall flag that is neither 0 nor 1 must not read as "did not fall".
            let fallen = match g(r, fallen) {
                0.0 => false,
                1.0 => true,
                f => bail!(
                    "{}: data row {}: fallen = {f}, not 0 or 1",
                    path.display(),
                    n + 1
                ),
            };
            Ok(TruthRow {
                tick: g(r, base[0]) as u64,
                p_m: [g(r, base[1]), g(r, base[2]), g(r, base[3])],
                rpy_rad: [g(r, base[4]), g(r, base[5]), g(r, base[6])],
                v_world_m_s: v.map(|i| g(r, i)),
                fz_n: fz.map(|i| g(r, i)),
                foot_world_m: foot.map(|f| f.map(|i| g(r, i))),
                fallen,
            })
        })
        .collect()
}

/// Reads estimates.csv.
pub fn read_estimates(path: &Path) -> Result<Vec<EstRow>> {
    let (cols, rows) = read_table(path)?;
    let c = |n: &str| col(&cols, n, path);
    let (tick, body_ok, contact_ok, terrain_ok, gait_ok) = (
        c("tick")?,
        c("body_ok")?,
        c("contact_ok")?,
        c("terrain_ok")?,
        c("gait_ok")?,
    );
    let v = [c("vx_m_s")?, c("vy_m_s")?, c("vz_m_s")?];
    let (yaw, rel_h, slope, gait) = (
        c("yaw_rad")?,
        c("rel_height_m")?,
        c("slope_rad")?,
        c("gait")?,
    );
    let mut flag = [0usize; 4];
    let mut early = [0usize; 4];
    for (leg, name) in LEGS.iter().enumerate() {
        flag[leg] = c(&format!("contact_{name}"))?;
        early[leg] = c(&format!("early_{name}"))?;
    }
    let g = |r: &Vec<f64>, i: usize| r.get(i).copied().unwrap_or(f64::NAN);
    let on = |r: &Vec<f64>, i: usize| g(r, i) == 1.0;
    Ok(rows
        .iter()
        .map(|r| EstRow {
            tick: g(r, tick) as u64,
            body: on(r, body_ok).then(|| EstBody {
                v_world_m_s: v.map(|i| g(r, i)),
                yaw_rad: g(r, yaw),
                rel_height_m: g(r, rel_h),
            }),
            contact: on(r, contact_ok).then(|| EstContact {
                contact: flag.map(|i| on(r, i)),
                early: early.map(|i| on(r, i)),
            }),
            slope_rad: on(r, terrain_ok).then(|| g(r, slope)),
            gait: on(r, gait_ok).then(|| g(r, gait) as u8),
        })
        .collect())
}
