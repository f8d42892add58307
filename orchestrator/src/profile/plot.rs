//! The profile's pictures (SVG, plotters): latency histograms on log-log axes, and a per-tick
//! timeline of the stage latencies with the missed ticks marked.

use super::observer::Observed;
use super::probe::Floor;
use super::ticks::STAGES;
use anyhow::{Result, anyhow};
use plotters::prelude::*;
use sd_runtime::percentile::Percentiles;
use std::path::{Path, PathBuf};

/// Histogram buckets grow by this factor from 1 us.
const BUCKET_GROWTH: f64 = 1.25;
/// Timeline points per series at most (ticks are grouped, each group's maximum drawn).
const TIMELINE_POINTS: usize = 1500;
/// Latency axes (us), log scale.
const US_AXIS: std::ops::Range<f64> = 1.0..100_000.0;

const COLOURS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(214, 39, 40),
    RGBColor(23, 190, 207),
    RGBColor(80, 80, 80),
];

fn err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("drawing: {e:?}")
}

/// (bucket centre in us, ticks in it) of a distribution recorded in ns.
fn histogram_points(p: &Percentiles) -> Vec<(f64, f64)> {
    p.log_buckets(1000, BUCKET_GROWTH)
        .into_iter()
        .map(|(lo, hi, n)| (((lo.max(1) as f64) * hi as f64).sqrt() / 1e3, n as f64))
        // The axis starts at 1 us; what is below is in the report's figures, not drawn.
        .filter(|(us, _)| *us >= US_AXIS.start)
        .collect()
}

/// Draws `histograms.svg` and `timeline.svg` into `dir`; returns their paths.
pub fn draw(o: &Observed, floor: &Floor, dir: &Path) -> Result<Vec<PathBuf>> {
    let hist = dir.join("histograms.svg");
    let timeline = dir.join("timeline.svg");
    let mut series: Vec<(&str, &Percentiles)> = STAGES
        .iter()
        .enumerate()
        .map(|(i, s)| (s.name(), &o.deadline.stages[i]))
        .collect();
    series.push(("e2e", &o.deadline.e2e));
    series.push(("mpc request->solution", &o.mpc_latency));
    series.push(("floor (probe wake-up)", &floor.late));
    draw_histograms(&hist, &series)?;
    draw_timeline(&timeline, o)?;
    Ok(vec![hist, timeline])
}

fn draw_histograms(path: &Path, series: &[(&str, &Percentiles)]) -> Result<()> {
    let root = SVGBackend::new(path, (1000, 620)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let most = series
        .iter()
        .map(|(_, p)| p.count())
        .max()
        .unwrap_or(1)
        .max(1);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "stairdog profile: latency per stage (log-log)",
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(64)
        .build_cartesian_2d(US_AXIS.log_scale(), (0.8..most as f64 * 2.0).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("latency (us)")
        .y_desc("ticks per bucket (x1.25 wide)")
        .draw()
        .map_err(err)?;
    for (i, (name, p)) in series.iter().enumerate() {
        let c = COLOURS[i % COLOURS.len()];
        chart
            .draw_series(LineSeries::new(histogram_points(p), c.stroke_width(2)))
            .map_err(err)?
            .label(*name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
    }
    legend_and_save(&mut chart, &root)
}

fn draw_timeline(path: &Path, o: &Observed) -> Result<()> {
    let tl = &o.deadline.timeline;
    let root = SVGBackend::new(path, (1200, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let t0 = tl.first().map_or(0, |p| p.tick);
    let t_s = |tick: u64| (tick - t0) as f64 * shm_types::TICK_S;
    let span = tl.last().map_or(1.0, |p| t_s(p.tick)).max(0.01);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "stairdog profile: stage latencies per tick (max of each group of ticks), misses in red",
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..span, US_AXIS.log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("time since the warm-up (s)")
        .y_desc("latency (us)")
        .draw()
        .map_err(err)?;
    let group = tl.len().div_ceil(TIMELINE_POINTS).max(1);
    let mut lines: Vec<(&str, Vec<(f64, f64)>)> = STAGES
        .iter()
        .map(|s| (s.name(), Vec::with_capacity(TIMELINE_POINTS)))
        .collect();
    lines.push(("e2e", Vec::with_capacity(TIMELINE_POINTS)));
    for chunk in tl.chunks(group) {
        let t = t_s(chunk[0].tick);
        for (i, line) in lines.iter_mut().enumerate() {
            let v = chunk
                .iter()
                .map(|p| {
                    if i < STAGES.len() {
                        p.stage_us[i]
                    } else {
                        p.e2e_us
                    }
                })
                .fold(0.0f32, f32::max);
            if v > 0.0 {
                line.1.push((t, f64::from(v)));
            }
        }
    }
    for (i, (name, pts)) in lines.into_iter().enumerate() {
        let c = COLOURS[i % COLOURS.len()];
        chart
            .draw_series(LineSeries::new(pts, c.stroke_width(1)))
            .map_err(err)?
            .label(name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
    }
    let deadline_us = super::observer::COMMAND_DEADLINE_NS as f64 / 1e3;
    chart
        .draw_series(LineSeries::new(
            [(0.0, deadline_us), (span, deadline_us)],
            BLACK.stroke_width(1),
        ))
        .map_err(err)?
        .label("command deadline (1.6 ms)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK));
    chart
        .draw_series(tl.iter().filter(|p| p.missed).map(|p| {
            let y = if p.e2e_us > 0.0 {
                f64::from(p.e2e_us)
            } else {
                deadline_us
            };
            Circle::new((t_s(p.tick), y), 4, RED.filled())
        }))
        .map_err(err)?;
    legend_and_save(&mut chart, &root)
}

/// Draws the chart's legend and writes the picture.
fn legend_and_save<'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, SVGBackend<'a>, CT>,
    root: &DrawingArea<SVGBackend<'a>, plotters::coord::Shift>,
) -> Result<()> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_points_keep_every_tick() {
        let p = Percentiles::of([1_500, 30_000, 31_000, 2_000_000]);
        let pts = histogram_points(&p);
        assert_eq!(pts.iter().map(|x| x.1).sum::<f64>(), 4.0);
        assert!(pts.windows(2).all(|w| w[0].0 < w[1].0), "{pts:?}");
        // 30 and 31 us share one x1.25 bucket, centred between them.
        assert!(
            pts.iter()
                .any(|&(x, n)| n == 2.0 && (25.0..40.0).contains(&x)),
            "{pts:?}"
        );
    }
}
