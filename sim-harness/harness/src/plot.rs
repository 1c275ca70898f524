//! Plots of a run, as SVG and PNG: robot paths with sensors and the light (like the
//! paper's Fig. 3), and H(t), the largest centroid residual and the tracking error over
//! time; a comparison overlays both modes, a sweep draws its success rates.
//!
//! Every figure is drawn twice from the same code, once into an SVG string and once into
//! an RGB buffer encoded as PNG, and each file is written atomically. PNG text uses the
//! font bundled by `epaint_default_fonts` (Ubuntu Light), so no system font is needed.

use std::path::Path;
use std::sync::Once;

use anyhow::Context;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::scenario::Scenario;
use crate::sim::Simulation;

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

type DrawResult = Result<(), Box<dyn std::error::Error>>;

/// A figure that can be drawn on any plotters backend.
trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static;
}

/// Writes `paths.svg|png` and `metrics.svg|png` into `dir`; returns the figure names.
///
/// # Errors
/// Drawing or I/O errors, with the file name.
pub fn write_plots(dir: &Path, scenario: &Scenario, sim: &Simulation) -> anyhow::Result<Vec<&'static str>> {
    write_figure(dir, "paths", PATHS_SIZE, &Paths { scenario, sim })?;
    write_figure(dir, "metrics", METRICS_SIZE, &Metrics { runs: &[("run", sim)] })?;
    Ok(vec!["paths", "metrics"])
}

/// Writes `compare.svg|png` (H(t), the residual and the tracking error of both modes
/// overlaid) and each mode's paths (`paths-sync`, `paths-async`); returns the names.
///
/// # Errors
/// Drawing or I/O errors.
pub fn write_compare_plot(
    dir: &Path,
    scenario: &Scenario,
    sync: &Simulation,
    asynchronous: &Simulation,
) -> anyhow::Result<Vec<&'static str>> {
    write_figure(dir, "compare", METRICS_SIZE, &Metrics { runs: &[("sync", sync), ("async", asynchronous)] })?;
    write_figure(dir, "paths-sync", PATHS_SIZE, &Paths { scenario, sim: sync })?;
    write_figure(dir, "paths-async", PATHS_SIZE, &Paths { scenario, sim: asynchronous })?;
    Ok(vec!["compare", "paths-sync", "paths-async"])
}

const PATHS_SIZE: (u32, u32) = (640, 640);
const METRICS_SIZE: (u32, u32) = (1200, 420);

/// Draws `figure` in memory as `NAME.svg` and `NAME.png` and writes both atomically, so
/// an interrupted run never leaves half a file.
fn write_figure(dir: &Path, name: &str, size: (u32, u32), figure: &impl Figure) -> anyhow::Result<()> {
    static FONT: Once = Once::new();
    FONT.call_once(|| {
        // The bundled font is valid; should registering fail, text is left out.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT);
    });
    let svg_path = dir.join(format!("{name}.svg"));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        draw_on(&root, figure).with_context(|| format!("drawing {}", svg_path.display()))?;
    }
    crate::report::write_atomically(&svg_path, svg.as_bytes())?;
    let png_path = dir.join(format!("{name}.png"));
    let mut rgb = vec![0_u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        draw_on(&root, figure).with_context(|| format!("drawing {}", png_path.display()))?;
    }
    let mut png_bytes = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut png_bytes, size.0, size.1);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().context("PNG header")?;
        writer.write_image_data(&rgb).context("PNG data")?;
    }
    crate::report::write_atomically(&png_path, &png_bytes)
}

fn draw_on<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, figure: &impl Figure) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    figure.draw(root).map_err(|e| anyhow::anyhow!("{e}"))?;
    root.present().map_err(|e| anyhow::anyhow!("{e}"))
}

/// A short tick label: three significant digits, in scientific notation outside
/// [1e-3, 1e4).
fn tick(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    if !(1e-3..1e4).contains(&v.abs()) {
        return format!("{v:.2e}");
    }
    let digits = (2 - v.abs().log10().floor() as i32).clamp(0, 6) as usize; // |v| in [1e-3, 1e4)
    let s = format!("{v:.digits$}");
    if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s }
}

struct Paths<'a> {
    scenario: &'a Scenario,
    sim: &'a Simulation,
}

impl Figure for Paths<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        draw_paths(root, self.scenario, self.sim)
    }
}

struct Metrics<'a> {
    runs: &'a [(&'a str, &'a Simulation)],
}

impl Figure for Metrics<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        draw_metrics(root, self.runs)
    }
}

struct Sweep<'a> {
    lines: &'a [crate::sweep::SweepLine],
}

impl Figure for Sweep<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        draw_sweep(root, self.lines)
    }
}

fn draw_paths<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, scenario: &Scenario, sim: &Simulation) -> DrawResult
where
    DB::ErrorType: 'static,
{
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

fn draw_metrics<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, runs: &[(&str, &Simulation)]) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let areas = root.split_evenly((1, 3));
    let t_end = runs.iter().filter_map(|(_, s)| s.rounds.last()).map(|r| r.t_s).fold(1e-9, f64::max);
    type Pick = fn(&crate::sim::RoundRecord) -> f64;
    let panels: [(&DrawingArea<DB, Shift>, &str, Pick); 3] = [
        (&areas[0], "coverage cost H (eq. 3)", |r| r.cost_h),
        (&areas[1], "max centroid residual (m)", |r| r.max_centroid_residual),
        (&areas[2], "tracking error |mean p - light| (m)", |r| r.tracking_error),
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
        let builder = || {
            let mut b = ChartBuilder::on(area);
            b.caption(title, ("sans-serif", 16)).margin(10).x_label_area_size(30).y_label_area_size(60);
            b
        };
        // A log axis for what falls over decades (H, the residual of a static light), a
        // linear one from zero for what stays within one.
        if hi > 30.0 * lo {
            let mut chart = builder().build_cartesian_2d(0.0..t_end, (lo * 0.8..hi * 1.25).log_scale())?;
            chart.configure_mesh().x_desc("t (s)").y_label_formatter(&|v| tick(*v)).draw()?;
            draw_lines(&mut chart, series, runs)?;
        } else {
            let mut chart = builder().build_cartesian_2d(0.0..t_end, 0.0..hi * 1.1)?;
            chart.configure_mesh().x_desc("t (s)").y_label_formatter(&|v| tick(*v)).draw()?;
            draw_lines(&mut chart, series, runs)?;
        }
    }
    Ok(())
}

/// One line per run, labelled with the run's name when there are several.
fn draw_lines<'a, DB, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<plotters::coord::types::RangedCoordf64, Y>>,
    series: Vec<Vec<(f64, f64)>>,
    runs: &[(&str, &Simulation)],
) -> DrawResult
where
    DB: DrawingBackend + 'a,
    DB::ErrorType: 'static,
    Y: plotters::coord::ranged1d::Ranged<ValueType = f64>,
{
    for (k, (points, (label, _))) in series.into_iter().zip(runs).enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        chart
            .draw_series(LineSeries::new(points, color.stroke_width(2)))?
            .label(*label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2)));
    }
    if runs.len() > 1 {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
    }
    Ok(())
}

/// Writes `sweep.svg|png`: the success rate against the number of static sensors, one
/// line per noise level, thick without and thin with dots with onboard readings.
///
/// # Errors
/// Drawing or I/O errors.
pub fn write_sweep_plot(dir: &Path, lines: &[crate::sweep::SweepLine]) -> anyhow::Result<Vec<&'static str>> {
    write_figure(dir, "sweep", METRICS_SIZE, &Sweep { lines })?;
    Ok(vec!["sweep"])
}

fn draw_sweep<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, lines: &[crate::sweep::SweepLine]) -> DrawResult
where
    DB::ErrorType: 'static,
{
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_short() {
        assert_eq!(tick(0.7000000000000001), "0.7");
        assert_eq!(tick(0.0125), "0.0125");
        assert_eq!(tick(150.0), "150");
        assert_eq!(tick(1e-5), "1.00e-5");
        assert_eq!(tick(0.0), "0");
    }

    #[test]
    fn a_run_writes_each_figure_as_svg_and_png_and_an_index_shows_them() {
        let scenario = Scenario::load("paper").unwrap();
        let sim = crate::sim::simulate(&scenario, crate::sim::Mode::Sync).unwrap();
        let summary = crate::report::Summary::of(&scenario, crate::sim::Mode::Sync, &sim, 0.0);
        let dir = tempfile::tempdir().unwrap();
        crate::report::write_report(dir.path(), &scenario, &summary, &sim).unwrap();
        for name in ["paths", "metrics"] {
            let png = std::fs::read(dir.path().join(format!("{name}.png"))).unwrap();
            assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{name}.png is a PNG");
            let decoder = png::Decoder::new(std::io::Cursor::new(png));
            let info = decoder.read_info().unwrap().info().clone();
            assert!(info.width >= 640 && info.height >= 420, "{name}: {}x{}", info.width, info.height);
            let svg = std::fs::read_to_string(dir.path().join(format!("{name}.svg"))).unwrap();
            assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"), "{name}.svg is whole");
        }
        let index = std::fs::read_to_string(dir.path().join("index.html")).unwrap();
        for needle in
            ["paths.png", "metrics.png", "metrics.svg", "summary.json", "run.mcap", "converged", "player-data"]
        {
            assert!(index.contains(needle), "index.html lacks {needle}");
        }
    }
}
