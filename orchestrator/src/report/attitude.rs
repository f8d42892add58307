//! `attitude.svg`: roll, pitch and height over time, ground truth against the estimator and the
//! support plane it fitted (contact_terrain's plane seen along the estimated heading).

use super::{RunData, decimated, range_of};
use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

const TRUTH: RGBColor = RGBColor(0, 0, 0);
const ESTIMATE: RGBColor = RGBColor(31, 119, 180);
const PLANE: RGBColor = RGBColor(255, 127, 14);

/// One line of a panel.
struct Series {
    label: &'static str,
    colour: RGBColor,
    points: Vec<(f64, f64)>,
}

/// Draws the three panels of `run` into `path`.
pub fn draw(run: &RunData, path: &Path) -> Result<()> {
    let root = SVGBackend::new(path, (1400, 900)).into_drawing_area();
    root.fill(&WHITE)?;
    let note = if run.estimates.is_some() {
        ""
    } else {
        " (no estimates.csv: --record-estimates adds the estimator and the plane)"
    };
    let root = root.titled(
        &format!(
            "{} world, seed {}: truth vs estimate{note}",
            run.scenario, run.seed
        ),
        ("sans-serif", 18),
    )?;
    let panels = root.split_evenly((3, 1));
    let truth = |v: &[f64]| -> Vec<(f64, f64)> {
        decimated(run.t_s.len())
            .map(|i| (run.t_s[i], v[i]))
            .collect()
    };
    let estimate = |pick: &dyn Fn(&super::Estimates, usize) -> Option<f64>| -> Vec<(f64, f64)> {
        let Some(e) = &run.estimates else {
            return Vec::new();
        };
        decimated(e.row.len())
            .filter_map(|k| pick(e, k).map(|v| (run.t_s[e.row[k]], v)))
            .collect()
    };
    let line = |label, colour, points| Series {
        label,
        colour,
        points,
    };
    type Pick = fn(&super::Estimates, usize) -> Option<f64>;
    let angles: [(&str, &[f64], Pick, Pick); 2] = [
        (
            "roll (rad)",
            &run.roll_rad,
            |e, k| e.roll_rad[k],
            |e, k| e.plane_roll_rad[k],
        ),
        (
            "pitch (rad)",
            &run.pitch_rad,
            |e, k| e.pitch_rad[k],
            |e, k| e.plane_pitch_rad[k],
        ),
    ];
    for (area, (y_desc, truth_rad, est, plane)) in panels.iter().zip(angles) {
        panel(
            area,
            y_desc,
            &[
                line("truth", TRUTH, truth(truth_rad)),
                line("estimator", ESTIMATE, estimate(&est)),
                line("support plane", PLANE, estimate(&plane)),
            ],
        )?;
    }
    panel(
        &panels[2],
        "height (m)",
        &[
            line(
                "truth, above the ground",
                TRUTH,
                truth(&run.height_above_ground_m),
            ),
            line(
                "estimator, above the support plane",
                ESTIMATE,
                estimate(&|e, k| e.rel_height_m[k]),
            ),
        ],
    )?;
    root.present()?;
    Ok(())
}

/// One panel: the series over time (s).
fn panel(area: &DrawingArea<SVGBackend, Shift>, y_desc: &str, series: &[Series]) -> Result<()> {
    let (t0, t1) = range_of(
        series.iter().flat_map(|s| &s.points).map(|p| &p.0),
        0.0,
        (0.0, 1.0),
    );
    let (y0, y1) = range_of(
        series.iter().flat_map(|s| &s.points).map(|p| &p.1),
        0.02,
        (-0.1, 0.1),
    );
    let mut chart = ChartBuilder::on(area)
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(t0..t1.max(t0 + 1e-3), y0..y1)?;
    chart
        .configure_mesh()
        .x_desc("sim time (s)")
        .y_desc(y_desc)
        .draw()?;
    for s in series.iter().filter(|s| !s.points.is_empty()) {
        let style = s.colour.stroke_width(if s.colour == TRUTH { 2 } else { 1 });
        chart
            .draw_series(LineSeries::new(s.points.iter().copied(), style))?
            .label(s.label)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], style));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}
