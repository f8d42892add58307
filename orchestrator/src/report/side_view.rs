//! `side_view.svg`: the world from the side (x forward, z up) with the trunk's and the feet's
//! paths and the touchdowns.

use super::{RunData, Touchdown, decimated, range_of};
use anyhow::Result;
use plotters::prelude::*;
use std::path::Path;

/// Leg colours, in leg order FR, FL, RR, RL.
pub const LEG_COLOURS: [RGBColor; 4] = [
    RGBColor(214, 39, 40),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];
const GROUND: RGBColor = RGBColor(120, 120, 120);
const EARLY: RGBColor = RGBColor(255, 127, 14);
const LATE: RGBColor = RGBColor(23, 190, 207);
const LEG_NAMES: [&str; 4] = ["FR", "FL", "RR", "RL"];

/// Draws the side view of `run` into `path`.
pub fn draw(run: &RunData, path: &Path) -> Result<()> {
    // The whole flight is shown, however far the robot got.
    let stairs_x = run.stairs_profile.iter().flatten().map(|(x, _)| x);
    let xs = run
        .x_m
        .iter()
        .chain(run.foot_x_m.iter().flatten())
        .chain(stairs_x);
    let (x0, x1) = range_of(xs, 0.2, (-1.0, 1.0));
    let zs = run
        .z_m
        .iter()
        .chain(run.foot_z_m.iter().flatten())
        .chain(&run.ground_z_m)
        .chain(run.stairs_profile.iter().flatten().map(|(_, z)| z));
    let (z0, z1) = range_of(zs, 0.05, (-0.1, 0.5));
    let root = SVGBackend::new(path, (1600, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let note = if run.estimates.is_some() {
        ""
    } else {
        " (no estimates.csv: --record-estimates adds the early / late touchdowns)"
    };
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "{} world, seed {}: side view, x forward, z up (z stretched){note}",
                run.scenario, run.seed
            ),
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, z0..z1)?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("z (m)")
        .draw()?;
    match &run.stairs_profile {
        Some(corners) => {
            let clipped = corners.iter().map(|&(x, z)| (x.clamp(x0, x1), z));
            chart
                .draw_series(LineSeries::new(clipped, GROUND.stroke_width(3)))?
                .label("stairs as built")
                .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], GROUND.stroke_width(3)));
        }
        None => {
            let pts = decimated(run.x_m.len()).map(|i| (run.x_m[i], run.ground_z_m[i]));
            chart
                .draw_series(LineSeries::new(pts, GROUND.stroke_width(3)))?
                .label("ground under the trunk")
                .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], GROUND.stroke_width(3)));
        }
    }
    for leg in 0..4 {
        let (fx, fz) = (&run.foot_x_m[leg], &run.foot_z_m[leg]);
        let style = LEG_COLOURS[leg].mix(0.6).stroke_width(1);
        chart
            .draw_series(LineSeries::new(
                decimated(fx.len()).map(|i| (fx[i], fz[i])),
                style,
            ))?
            .label(format!("{} foot", LEG_NAMES[leg]))
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], style));
    }
    chart
        .draw_series(LineSeries::new(
            decimated(run.x_m.len()).map(|i| (run.x_m[i], run.z_m[i])),
            BLACK.stroke_width(2),
        ))?
        .label("trunk")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    let truth_mark =
        |t: &Touchdown| Circle::new((t.x_m, t.z_m), 3, LEG_COLOURS[t.leg].mix(0.9).filled());
    chart
        .draw_series(run.touchdowns.iter().map(truth_mark))?
        .label(format!("touchdowns, truth ({})", run.touchdowns.len()))
        .legend(|(x, y)| Circle::new((x + 10, y), 3, BLACK.filled()));
    if let Some(e) = &run.estimates {
        chart
            .draw_series(
                e.early
                    .iter()
                    .map(|t| TriangleMarker::new((t.x_m, t.z_m), 7, EARLY.filled())),
            )?
            .label(format!("early touchdowns, estimated ({})", e.early.len()))
            .legend(|(x, y)| TriangleMarker::new((x + 10, y), 7, EARLY.filled()));
        chart
            .draw_series(
                e.late
                    .iter()
                    .map(|t| Cross::new((t.x_m, t.z_m), 6, LATE.stroke_width(2))),
            )?
            .label(format!("late touchdowns, estimated ({})", e.late.len()))
            .legend(|(x, y)| Cross::new((x + 10, y), 6, LATE.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}
