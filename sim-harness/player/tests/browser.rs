//! The rendered page in a real browser: Debian's headless Chromium opens it with
//! `#selftest`, the page drives its own controls and writes what it then shows (read from
//! its state and its canvases' pixels) into the DOM, and these tests judge those numbers
//! against the synthetic runs' closed-form paths.

mod common;

use std::path::Path;
use std::time::Duration;

use common::*;
use run_player::{PlayerRun, QUANTUM_OF_SIDE, render_html};
use serde_json::Value;

/// Virtual time the page may use; idle time is skipped, so this costs little wall time.
const VIRTUAL_BUDGET_MS: u32 = 60_000;
/// Wall-clock limit on one chromium run.
const DEADLINE: Duration = Duration::from_secs(240);

fn write_page(dir: &Path, name: &str, title: &str, runs: &[PlayerRun]) -> std::path::PathBuf {
    let html = render_html(title, runs).expect("valid runs");
    let path = dir.join(name);
    std::fs::write(&path, html).expect("write page");
    keep_artifact(&path);
    path
}

fn f(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("{key} is not a number in {v}"))
}

fn f64_at(v: &Value, i: usize) -> f64 {
    v[i].as_f64().unwrap_or_else(|| panic!("[{i}] is not a number in {v}"))
}

fn rgb(v: &Value) -> [i64; 3] {
    let a = v.as_array().unwrap_or_else(|| panic!("not a colour: {v}"));
    [0, 1, 2].map(|i| a[i].as_i64().expect("channel"))
}

fn assert_colour_near(got: &Value, want: &Value, what: &str) {
    let (g, w) = (rgb(got), rgb(want));
    let off = (0..3).map(|i| (g[i] - w[i]).abs()).max().unwrap_or(0);
    assert!(off <= 3, "{what}: pixel {g:?}, expected {w:?}");
}

fn assert_colour_differs(a: &Value, b: &Value, what: &str) {
    assert_ne!(rgb(a), rgb(b), "{what}: both pixels are {a}");
}

/// Index of the frame a run shows at `t_s`: the last at or before it (the first before
/// the run starts).
fn frame_at(times_s: &[f64], t_s: f64) -> usize {
    times_s.iter().rposition(|&t| t <= t_s + 1e-9).unwrap_or(0)
}

/// The probe robot in a snapshot's run `run` is drawn at `want` (metres, within one grid
/// step) with its own colour, which is not the page background.
fn assert_probe_drawn(snapshot: &Value, run: usize, want_m: [f64; 2], quantum_m: f64, what: &str) {
    let view = &snapshot["runs"][run];
    let robot = &view["robot"];
    assert!(robot.is_object(), "{what}: probe robot not drawn: {view}");
    let (x, y) = (f(robot, "x"), f(robot, "y"));
    assert!(
        (x - want_m[0]).abs() <= quantum_m && (y - want_m[1]).abs() <= quantum_m,
        "{what}: robot drawn at ({x}, {y}), its path is at {want_m:?}"
    );
    assert_colour_near(&robot["rgba"], &robot["expected_rgb"], &format!("{what}: robot pixel"));
    assert_colour_differs(&robot["rgba"], &view["background_rgba"], &format!("{what}: robot vs background"));
}

fn print_draw_times(report: &Value) {
    println!("page startup: {}", report["startup"]);
    let draw = &report["draw_ms"];
    println!("draw times: {}", draw["what"]);
    let line = |s: &Value| {
        format!(
            "mean {:.2} ms, median {:.2} ms, p95 {:.2} ms, max {:.2} ms",
            f(s, "mean"),
            f(s, "median"),
            f(s, "p95"),
            f(s, "max")
        )
    };
    for run in draw["per_run"].as_array().expect("per-run timings") {
        println!(
            "run {}: {} robots, {} cell vertices, canvas {} px, cells {}, trails {}",
            run["label"], run["robots_max"], run["cell_vertices_max"], run["canvas_px"], run["cells"], run["trails"]
        );
        println!("  play ({} frames): {}", run["play"]["count"], line(&run["play"]));
        println!("  seek ({} frames): {}", run["seek"]["count"], line(&run["seek"]));
    }
    println!("run 0, seek, mean ms by layers: {}", draw["run0_mean_by_layers"]);
    let whole = &draw["full_render"];
    println!("full render, every canvas and chart ({} samples): {}", whole["count"], line(whole));
}

fn assert_done(report: &Value) {
    assert_eq!(report["status"], "done", "self-test did not finish: {report}");
}

#[test]
fn compare_page_replays_both_runs_on_one_clock() {
    let dir = tempfile::tempdir().expect("temp dir");
    let sync_times = small_sync_times_s();
    let async_times = small_async_times_s();
    let runs = [small_run("sync", &sync_times, 0.0), small_run("async", &async_times, 1.0)];
    let page = write_page(dir.path(), "compare.html", "sync vs async", &runs);
    let report = run_selftest(dir.path(), &page, VIRTUAL_BUDGET_MS, DEADLINE);
    assert_done(&report);
    let quantum_m = 2.0 * QUANTUM_OF_SIDE;

    // What the page decoded: frames per run and robots per frame (joins and a death).
    for (i, run) in runs.iter().enumerate() {
        let seen = &report["runs"][i];
        assert_eq!(seen["frames"], run.frames.len(), "run {i}");
        let counts: Vec<usize> = run.frames.iter().map(|f| f.robots.len()).collect();
        assert_eq!(seen["robots_per_frame"], serde_json::json!(counts), "run {i}");
    }
    assert_eq!(report["probe_id"], 0);
    // One chart per metric name, a line per run.
    let charts = report["charts"].as_array().expect("charts");
    assert_eq!(charts.len(), 3);
    assert!(charts.iter().all(|c| c["lines"] == 2), "{charts:?}");
    // The clock spans both runs: sync starts at 0 s, both end by 10 s.
    let (t_min, t_max) = (0.0, 10.0);
    let range = &report["t_range"];
    assert_eq!([range[0].as_f64(), range[1].as_f64()], [Some(t_min), Some(t_max)]);

    // At the start: frame 0 of each run, robot 0 at its start, the light where it is.
    let initial = &report["initial"];
    assert_eq!(f(initial, "t"), t_min);
    assert_eq!(initial["time_label"], "t = 0.000 s");
    assert_eq!(initial["runs"][0]["k"], 0);
    assert_eq!(initial["runs"][1]["k"], 0);
    assert_probe_drawn(initial, 0, small_path_m(0, 0.0), quantum_m, "initial sync");
    // The async run has not started at 0 s: it shows its first frame, at 0.1 s.
    assert_probe_drawn(initial, 1, small_path_m(0, async_times[0]), quantum_m, "initial async");
    let light = &initial["runs"][0]["light"];
    assert_colour_near(&light["rgba"], &light["expected_rgb"], "light pixel");

    // The slider moved to the middle: the time, the label, the frames and robot 0 follow.
    let t_mid = f(&report, "slider_set_to");
    assert_eq!(t_mid, 5.0);
    let mid = &report["after_slider"];
    assert!((f(mid, "t") - t_mid).abs() < 1e-9, "{mid}");
    assert_eq!(mid["time_label"], "t = 5.000 s");
    let k_sync = frame_at(&sync_times, t_mid);
    let k_async = frame_at(&async_times, t_mid);
    assert_eq!(mid["runs"][0]["k"], k_sync);
    assert_eq!(mid["runs"][1]["k"], k_async);
    assert_probe_drawn(mid, 0, small_path_m(0, sync_times[k_sync]), quantum_m, "mid sync");
    assert_probe_drawn(mid, 1, small_path_m(0, async_times[k_async]), quantum_m, "mid async");
    assert_ne!(initial["runs"][0]["robot"]["px"], mid["runs"][0]["robot"]["px"]);
    assert_eq!(mid["runs"][0]["robots_drawn"], small_alive(k_sync).len());

    // Each metric cursor moved right with the time, and is drawn in the cursor colour.
    for (c0, c1) in initial["charts"].as_array().expect("charts").iter().zip(mid["charts"].as_array().expect("charts"))
    {
        assert!(f(c1, "cursor_x") > f(c0, "cursor_x") + 10.0, "{c0} -> {c1}");
        assert_colour_near(&c0["cursor_rgba"], &c0["cursor_expected_rgb"], "initial cursor");
        assert_colour_near(&c1["cursor_rgba"], &c1["cursor_expected_rgb"], "mid cursor");
    }

    // Each layer paints where it must: turning it off through its control changes the
    // pixel, turning it back on restores it.
    let layers = &report["layers"];
    for name in ["trails", "cells", "targets"] {
        let probe = &layers[name];
        assert!(probe.is_object(), "no {name} probe: {layers}");
        assert_colour_differs(&probe["on_rgba"], &probe["off_rgba"], name);
        assert_eq!(probe["on_rgba"], probe["on_again_rgba"], "{name}");
    }

    // The pointer: hovering robot 0 shows its numbers; the wheel zooms about the pointer
    // (robot 0, off-centre, moves away from the centre); a double-click resets the view.
    let pointer = &report["pointer"];
    assert_eq!(pointer["hover_id"], 0, "{pointer}");
    assert_eq!(pointer["tooltip_shown"], true);
    let tip = pointer["tooltip"].as_str().expect("tooltip text");
    let [x, y] = small_path_m(0, sync_times[k_sync]);
    assert!(tip.contains("robot 0") && tip.contains(&format!("position ({x:.4}, {y:.4}) m")), "{tip}");
    assert_eq!(pointer["tooltip_shown_after_leave"], false);
    assert!(pointer["hover_id_after_leave"].is_null());
    assert!(f(pointer, "zoom") > 1.5, "{pointer}");
    let distance = |p: &Value| {
        let c = &pointer["centre_px"];
        let (dx, dy) = (f64_at(p, 0) - f64_at(c, 0), f64_at(p, 1) - f64_at(c, 1));
        dx.hypot(dy)
    };
    let zoom = f(pointer, "zoom");
    let before = distance(&pointer["robot_px_before"]);
    let zoomed = distance(&pointer["robot_px_zoomed"]);
    assert!((zoomed - zoom * before).abs() < 1.0, "zoom {zoom}: {before} px -> {zoomed} px");
    assert_eq!(f(pointer, "zoom_after_reset"), 1.0);
    assert_eq!(pointer["robot_px_after_reset"], pointer["robot_px_before"]);

    // Right: the next frame time of either run; Left: back.
    let mut union: Vec<f64> = sync_times.iter().chain(&async_times).copied().collect();
    union.sort_by(f64::total_cmp);
    let next = *union.iter().find(|&&t| t > t_mid + 1e-9).expect("a later frame");
    let right = &report["after_key_right"];
    assert!((f(right, "t") - next).abs() < 1e-9, "Right went to {} not {next}", right["t"]);
    assert_eq!(right["runs"][0]["k"], frame_at(&sync_times, next));
    assert_eq!(right["runs"][1]["k"], frame_at(&async_times, next));
    let left = &report["after_key_left"];
    assert!((f(left, "t") - t_mid).abs() < 1e-9, "Left went to {}", left["t"]);

    // A click at a quarter of a chart's width seeks to a quarter of the clock (within a
    // pixel's worth of time).
    let click = &report["chart_click"];
    let fraction = f(click, "fraction");
    let pixel_s = (t_max - t_min) / f(click, "plot_width_px");
    let clicked = &report["after_chart_click"];
    let want = t_min + fraction * (t_max - t_min);
    assert!((f(clicked, "t") - want).abs() <= pixel_s, "click seeked to {} not {want}", clicked["t"]);
    assert_eq!(clicked["runs"][0]["k"], frame_at(&sync_times, f(clicked, "t")));

    // Play advances the clock through animation frames; pause holds it.
    let play = &report["play"];
    assert_eq!(play["label_before"], "Play");
    assert_eq!(play["label_playing"], "Pause");
    assert_eq!(play["playing"], true);
    assert_eq!(play["advanced"], true, "{play}");
    assert!(play["ticks"].as_u64().expect("ticks") >= 3);
    assert!(f(play, "t_playing") > f(play, "t_before"), "{play}");
    let k_played = frame_at(&sync_times, f(play, "t_playing"));
    assert!(k_played >= 1, "play stopped in frame 0: {play}");
    assert_eq!(play["snapshot"]["runs"][0]["k"], k_played);
    assert_probe_drawn(&play["snapshot"], 0, small_path_m(0, sync_times[k_played]), quantum_m, "playing");
    assert_eq!(play["label_paused"], "Play");
    assert_eq!(play["t_after_pause_wait"], play["t_paused"]);

    // Every frame of both runs was drawn at least once by the timing pass alone.
    let frames_total = sync_times.len() + async_times.len();
    assert!(report["frames_drawn"].as_u64().expect("frames drawn") as usize >= frames_total + 4);
    print_draw_times(&report);
}

#[test]
fn thousand_robots_over_fifty_frames_replay() {
    let (columns, rows, frames) = (40, 25, 50);
    let dir = tempfile::tempdir().expect("temp dir");
    let run = grid_run("1000 robots", columns, rows, frames);
    let times: Vec<f64> = run.frames.iter().map(|f| f.t_s).collect();
    let page = write_page(dir.path(), "thousand.html", "1,000 robots", std::slice::from_ref(&run));
    let bytes = std::fs::metadata(&page).expect("page").len();
    println!("page size at 1,000 robots x 50 frames: {:.2} MB", bytes as f64 / 1e6);
    let report = run_selftest(dir.path(), &page, VIRTUAL_BUDGET_MS, DEADLINE);
    assert_done(&report);
    let quantum_m = QUANTUM_OF_SIDE;

    assert_eq!(report["runs"][0]["frames"], frames);
    assert_eq!(report["runs"][0]["robots_per_frame"], serde_json::json!(vec![1000; frames]));
    let initial = &report["initial"];
    assert_probe_drawn(initial, 0, grid_path_m(0, columns, rows, 0.0), quantum_m, "initial");
    let mid = &report["after_slider"];
    let t_mid = f(&report, "slider_set_to");
    let k = frame_at(&times, t_mid);
    assert_eq!(mid["runs"][0]["k"], k);
    assert_probe_drawn(mid, 0, grid_path_m(0, columns, rows, times[k]), quantum_m, "mid");
    assert_ne!(initial["runs"][0]["robot"]["px"], mid["runs"][0]["robot"]["px"]);
    let c0 = &initial["charts"][0];
    let c1 = &mid["charts"][0];
    assert!(f(c1, "cursor_x") > f(c0, "cursor_x"), "{c0} -> {c1}");
    let play = &report["play"];
    assert_eq!(play["advanced"], true, "{play}");
    let k_played = frame_at(&times, f(play, "t_playing"));
    assert!(k_played >= 1, "play stopped in frame 0: {play}");
    assert_probe_drawn(&play["snapshot"], 0, grid_path_m(0, columns, rows, times[k_played]), quantum_m, "playing");

    let per_run = &report["draw_ms"]["per_run"][0];
    assert_eq!(per_run["play"]["count"], frames);
    assert_eq!(per_run["seek"]["count"], frames);
    assert_eq!(per_run["robots_max"], 1000);
    print_draw_times(&report);
}

#[test]
fn degenerate_runs_and_hostile_labels_load() {
    let dir = tempfile::tempdir().expect("temp dir");
    let title = "sync </script><script>document.title = 'owned'</script> & <b>more</b>";
    let label = "</script><!-- a label";
    let one_robot = PlayerRun {
        label: label.into(),
        region_m: [-1.0, -1.0, 1.0, 1.0],
        sensors_m: vec![],
        frames: vec![run_player::Frame {
            t_s: 0.0,
            robots: vec![run_player::RobotFrame {
                id: 7,
                position_m: [0.5, -0.5],
                target_m: [0.5, -0.5],
                // No cell known.
                cell_m: vec![],
            }],
            light_m: [0.0, 0.0],
            estimate_m: None,
        }],
        metrics: vec![],
    };
    let no_frames = PlayerRun {
        label: "empty".into(),
        region_m: [0.0, 0.0, 1.0, 1.0],
        sensors_m: vec![[0.5, 0.5]],
        frames: vec![],
        metrics: vec![],
    };
    let page = write_page(dir.path(), "degenerate.html", title, &[one_robot, no_frames]);
    let report = run_selftest(dir.path(), &page, VIRTUAL_BUDGET_MS, DEADLINE);
    assert_done(&report);
    // The title and the label arrive as text: no script of theirs ran.
    assert_eq!(report["title"], title);
    assert_eq!(report["heading"], title);
    assert_eq!(report["runs"][0]["label"], label);
    assert_eq!(report["runs"][0]["frames"], 1);
    assert_eq!(report["runs"][1]["frames"], 0);
    assert_eq!(report["probe_id"], 7);
    // One frame at one instant: the clock cannot run, the robot is still drawn.
    assert_probe_drawn(&report["initial"], 0, [0.5, -0.5], 2.0 * QUANTUM_OF_SIDE, "one robot");
    assert_eq!(report["play"]["playing"], false);
    assert_eq!(report["initial"]["runs"][1]["k"], -1);
    assert!(report["charts"].as_array().expect("charts").is_empty());
}

#[test]
fn screenshot_shows_a_drawn_page() {
    let dir = tempfile::tempdir().expect("temp dir");
    let runs = [small_run("sync", &small_sync_times_s(), 0.0), small_run("async", &small_async_times_s(), 1.0)];
    let page = write_page(dir.path(), "screenshot.html", "sync vs async", &runs);
    let png = dir.path().join("player.png");
    let out = run_chromium(
        dir.path(),
        &[
            "--virtual-time-budget=5000".into(),
            format!("--screenshot={}", png.display()),
            // Mid-run: trails, cells and the estimate all on screen.
            file_url(&page, "t=6.2"),
        ],
        DEADLINE,
    );
    assert!(out.status.success(), "chromium failed: {}; stderr:\n{}", out.status, tail(&out.stderr, 3000));
    let bytes = std::fs::read(&png).unwrap_or_else(|e| panic!("no screenshot at {}: {e}", png.display()));
    assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "not a PNG");
    // A blank 1280x800 page compresses to a few kB; this one has canvases and charts.
    assert!(bytes.len() > 30_000, "screenshot only {} bytes", bytes.len());
    keep_artifact(&png);
}
