//! SVG plots of a run: robot paths with sensors and the light (like the paper's Fig. 3),
//! and H(t) with the largest centroid residual over time.

use std::path::Path;

use anyhow::Context;
use plotters::prelude::*;

use crate::scenario::Scenario;
use crate::simulate::Simulation;

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(23, 190, 207),
];

/// Writes `paths.svg` and `metrics.svg` into `dir`.
///
/// # Errors
/// Drawing or I/O errors, with the file name.
pub fn write_plots(dir: &Path, scenario: &Scenario, sim: &Simulation) -> anyhow::Result<()> {
    write_svg(&dir.join("paths.svg"), PATHS_SIZE, |root| draw_paths(root, scenario, sim))?;
    write_svg(&dir.join("metrics.svg"), METRICS_SIZE, |root| draw_metrics(root, &[("run", sim)]))
}

const PATHS_SIZE: (u32, u32) = (640, 640);
const METRICS_SIZE: (u32, u32) = (900, 420);

type Area<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;

/// Draws into memory, then writes the file atomically (temporary file and rename), so an
/// interrupted run never leaves half an SVG.
fn write_svg(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&Area<'_>) -> Result<(), Box<dyn std::error::Error>>,
) -> anyhow::Result<()> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        draw(&root).map_err(|e| anyhow::anyhow!("{e}")).with_context(|| format!("drawing {}", path.display()))?;
        root.present().map_err(|e| anyhow::anyhow!("{e}")).with_context(|| format!("drawing {}", path.display()))?;
    }
    crate::report::write_atomically(path, svg.as_bytes())
}

/// Writes `compare.svg`: H(t) and the residual of both modes overlaid.
///
/// # Errors
/// Drawing or I/O errors.
pub fn write_compare_plot(dir: &Path, sync: &Simulation, asynchronous: &Simulation) -> anyhow::Result<()> {
    write_svg(&dir.join("compare.svg"), METRICS_SIZE, |root| {
        draw_metrics(root, &[("sync", sync), ("async", asynchronous)])
    })
}

fn draw_paths(root: &Area<'_>, scenario: &Scenario, sim: &Simulation) -> Result<(), Box<dyn std::error::Error>> {
    let (lo, hi) = scenario.region.bounding_box();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(root)
        .caption(format!("{}: robot paths (o), sensors (x), light (*)", scenario.file.name), ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(32)
        .y_label_area_size(44)
        .build_cartesian_2d(lo.x..hi.x, lo.y..hi.y)?;
    chart.configure_mesh().x_desc("x (m)").y_desc("y (m)").draw()?;
    let robots = scenario.robots.len();
    // Thin the trace for big swarms: at most 64 paths drawn.
    let stride = robots.div_ceil(64).max(1);
    for id in (0..robots).step_by(stride) {
        let color = PALETTE[(id / stride) % PALETTE.len()];
        let points: Vec<(f64, f64)> = sim.steps.iter().filter(|s| s.robot as usize == id).map(|s| (s.x, s.y)).collect();
        chart.draw_series(LineSeries::new(points.iter().copied(), color.stroke_width(1)))?;
        if let (Some(first), Some(last)) = (points.first(), points.last()) {
            chart.draw_series(std::iter::once(Circle::new(*first, 4, color.stroke_width(1))))?;
            chart.draw_series(std::iter::once(Circle::new(*last, 4, color.filled())))?;
        }
    }
    chart.draw_series(scenario.sensors.iter().map(|q| Cross::new((q.x, q.y), 6, BLACK.stroke_width(2))))?;
    let light = sim.light_true_final;
    chart.draw_series(std::iter::once(TriangleMarker::new((light.x, light.y), 7, RED.filled())))?;
    if let Some(e) = sim.light_estimate_final {
        chart.draw_series(std::iter::once(Text::new("*", (e.x, e.y), ("sans-serif", 28).into_font().color(&RED))))?;
    }
    Ok(())
}

fn draw_metrics(root: &Area<'_>, runs: &[(&str, &Simulation)]) -> Result<(), Box<dyn std::error::Error>> {
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(450);
    let t_end = runs.iter().filter_map(|(_, s)| s.rounds.last()).map(|r| r.t_s).fold(1e-9, f64::max);
    type Pick = fn(&crate::simulate::RoundRecord) -> f64;
    let panels: [(&Area<'_>, &str, Pick); 2] = [
        (&left, "coverage cost H (eq. 3)", |r| r.cost_h),
        (&right, "max centroid residual (m)", |r| r.max_centroid_residual),
    ];
    for (area, title, pick) in panels {
        let series: Vec<Vec<(f64, f64)>> = runs
            .iter()
            .map(|(_, sim)| {
                sim.rounds.iter().map(|r| (r.t_s, pick(r))).filter(|(_, v)| v.is_finite() && *v > 0.0).collect()
            })
            .collect();
        let lo = series.iter().flatten().map(|p| p.1).fold(f64::INFINITY, f64::min);
        let hi = series.iter().flatten().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
        if !(lo.is_finite() && hi.is_finite()) {
            continue;
        }
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_end, (lo * 0.8..hi * 1.25).log_scale())?;
        chart.configure_mesh().x_desc("t (s)").draw()?;
        for (k, (points, (label, _))) in series.into_iter().zip(runs).enumerate() {
            let color = PALETTE[k % PALETTE.len()];
            chart
                .draw_series(LineSeries::new(points, color.stroke_width(2)))?
                .label(*label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2)));
        }
        if runs.len() > 1 {
            chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw()?;
        }
    }
    Ok(())
}

/// Writes `sweep.svg`: the success rate against the number of static sensors, one line
/// per noise level, solid without and dashed-looking (points) with onboard readings.
///
/// # Errors
/// Drawing or I/O errors.
pub fn write_sweep_plot(dir: &Path, lines: &[crate::sweep::SweepLine]) -> anyhow::Result<()> {
    write_svg(&dir.join("sweep.svg"), METRICS_SIZE, |root| draw_sweep(root, lines))
}

fn draw_sweep(root: &Area<'_>, lines: &[crate::sweep::SweepLine]) -> Result<(), Box<dyn std::error::Error>> {
    root.fill(&WHITE)?;
    let counts = lines.iter().flat_map(|l| l.success_rate.iter().map(|p| p.0));
    let (lo, hi) = counts.fold((u32::MAX, 0), |(lo, hi), n| (lo.min(n), hi.max(n)));
    let (lo, hi) = (f64::from(lo.min(hi)), f64::from(hi.max(lo + 1)));
    let mut chart = ChartBuilder::on(root)
        .caption("runs that find the light and converge", ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(50)
        .build_cartesian_2d(lo..hi, 0.0..1.05)?;
    chart.configure_mesh().x_desc("static sensors").y_desc("success rate").draw()?;
    let noises: Vec<f64> = lines.iter().map(|l| l.noise_std).fold(Vec::new(), |mut v, n| {
        if !v.contains(&n) {
            v.push(n);
        }
        v
    });
    for l in lines {
        let k = noises.iter().position(|&n| n == l.noise_std).unwrap_or(0);
        let color = PALETTE[k % PALETTE.len()];
        let points: Vec<(f64, f64)> = l.success_rate.iter().map(|&(n, r)| (f64::from(n), r)).collect();
        let label = format!("noise {}{}", l.noise_std, if l.onboard { ", onboard" } else { "" });
        let width = if l.onboard { 1 } else { 3 };
        chart
            .draw_series(LineSeries::new(points.clone(), color.stroke_width(width)))?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(width)));
        if l.onboard {
            chart.draw_series(points.iter().map(|&p| Circle::new(p, 3, color.filled())))?;
        }
    }
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw()?;
    Ok(())
}
