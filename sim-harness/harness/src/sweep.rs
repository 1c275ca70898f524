//! `sim-harness sweep`: how few static sensors still find the light.
//!
//! The paper's stated aim is to need fewer static sensors. A sweep runs a scenario (sync,
//! in-process) for every number of static sensors in a range (placed uniformly at random
//! from each seed), every reading-noise level, and with and without robots' onboard
//! readings ([`crate::scenario::ScenarioFile::onboard_sensors`]). Each run counts as a
//! **success** when the final light estimate lies within [`SUCCESS_RADIUS_M`] of the
//! light and every robot reached its centroid (converged), so a swarm that settles into
//! a uniform CVT for want of an estimate is not a success.

use std::ops::RangeInclusive;

use serde::Serialize;

use crate::scenario::{Scenario, ScenarioFile, ScenarioLoadError};
use crate::sim::{Mode, SimulateError, simulate};

/// How close the final estimate must be to the light for a run to succeed, metres.
pub const SUCCESS_RADIUS_M: f64 = 0.05;

/// The success rate over placements that counts a sensor count as enough: 0.8, so that
/// one marginal placement in five (an estimate 5.3 cm off) does not hide a trend.
pub const ENOUGH_RATE: f64 = 0.8;

/// One run of the sweep.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SweepRun {
    /// Static sensors.
    pub sensors: u32,
    /// Reading noise (standard deviation of log-intensity).
    pub noise_std: f64,
    /// Robots' own readings used.
    pub onboard: bool,
    /// Placement seed.
    pub seed: u64,
    /// Distance of the final estimate from the light, metres (None: no estimate).
    pub estimate_error_m: Option<f64>,
    /// When every robot was within the tolerance of its centroid, seconds.
    pub converged_at_s: Option<f64>,
    /// Estimate within [`SUCCESS_RADIUS_M`] and converged.
    pub success: bool,
}

/// One (noise, onboard) configuration over the sensor range.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepLine {
    /// Reading noise.
    pub noise_std: f64,
    /// Robots' own readings used.
    pub onboard: bool,
    /// Success rate per sensor count, `(sensors, rate)`.
    pub success_rate: Vec<(u32, f64)>,
    /// Mean time to converge of the successful runs per sensor count (None: none).
    pub mean_converged_at_s: Vec<(u32, Option<f64>)>,
    /// The least sensor count from which at least [`ENOUGH_RATE`] of the runs (seeds)
    /// succeed, for it and every larger count in the range; None if the largest count
    /// still falls short.
    pub least_sensors: Option<u32>,
}

/// Why a sweep cannot run.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A sweep point makes an invalid scenario.
    #[error("sweep point with {sensors} sensors: {source}")]
    Scenario { sensors: u32, source: ScenarioLoadError },
    /// The simulation failed.
    #[error(transparent)]
    Simulate(#[from] SimulateError),
}

/// Runs the sweep over `sensors` x `noise` x {without, with onboard readings} x `seeds`
/// (starting at the scenario's seed), calling `progress` after each run.
///
/// # Errors
/// [`SweepError`] if a sweep point is not a valid scenario or a run fails.
pub fn run(
    base: &ScenarioFile,
    sensors: RangeInclusive<u32>,
    noise: &[f64],
    seeds: u32,
    mut progress: impl FnMut(),
) -> Result<Vec<SweepRun>, SweepError> {
    let mut runs = Vec::new();
    for &noise_std in noise {
        for onboard in [false, true] {
            for n in sensors.clone() {
                for s in 0..u64::from(seeds) {
                    let mut file = base.clone();
                    file.seed = base.seed + s;
                    file.sensors.grid = None;
                    file.sensors.positions = None;
                    file.sensors.random = Some(n);
                    file.sensors.noise_std = noise_std;
                    file.onboard_sensors = onboard;
                    let scenario =
                        Scenario::from_file(file).map_err(|source| SweepError::Scenario { sensors: n, source })?;
                    let sim = simulate(&scenario, Mode::Sync)?;
                    let t_end = scenario.file.duration_s;
                    let (light, _) = scenario.light_path.state_at(t_end);
                    let estimate_error_m = sim.light_estimate_final.map(|e| (e - light).norm());
                    let success =
                        estimate_error_m.is_some_and(|e| e < SUCCESS_RADIUS_M) && sim.converged_at_s.is_some();
                    runs.push(SweepRun {
                        sensors: n,
                        noise_std,
                        onboard,
                        seed: scenario.file.seed,
                        estimate_error_m,
                        converged_at_s: sim.converged_at_s,
                        success,
                    });
                    progress();
                }
            }
        }
    }
    Ok(runs)
}

/// Groups `runs` by (noise, onboard): success rates, times and the least sensor count.
pub fn lines(runs: &[SweepRun]) -> Vec<SweepLine> {
    let mut keys: Vec<(f64, bool)> = Vec::new();
    for r in runs {
        if !keys.iter().any(|&(n, o)| n == r.noise_std && o == r.onboard) {
            keys.push((r.noise_std, r.onboard));
        }
    }
    keys.into_iter()
        .map(|(noise_std, onboard)| {
            let mine: Vec<&SweepRun> =
                runs.iter().filter(|r| r.noise_std == noise_std && r.onboard == onboard).collect();
            let mut counts: Vec<u32> = mine.iter().map(|r| r.sensors).collect();
            counts.sort_unstable();
            counts.dedup();
            let at = |n: u32| mine.iter().filter(move |r| r.sensors == n);
            let success_rate: Vec<(u32, f64)> = counts
                .iter()
                .map(|&n| (n, at(n).filter(|r| r.success).count() as f64 / at(n).count().max(1) as f64))
                .collect();
            let mean_converged_at_s = counts
                .iter()
                .map(|&n| {
                    let ts: Vec<f64> = at(n).filter(|r| r.success).filter_map(|r| r.converged_at_s).collect();
                    (n, (!ts.is_empty()).then(|| ts.iter().sum::<f64>() / ts.len() as f64))
                })
                .collect();
            // The least count from which every larger count succeeds often enough.
            let mut least_sensors = None;
            for &(n, rate) in success_rate.iter().rev() {
                if rate < ENOUGH_RATE {
                    break;
                }
                least_sensors = Some(n);
            }
            SweepLine { noise_std, onboard, success_rate, mean_converged_at_s, least_sensors }
        })
        .collect()
}

/// The runs as CSV (header first).
pub fn csv(runs: &[SweepRun]) -> String {
    let mut out = String::from("sensors,noise_std,onboard,seed,estimate_error_m,converged_at_s,success\n");
    for r in runs {
        out.push_str(&format!(
            "{},{},{},{},{},{},{}\n",
            r.sensors,
            r.noise_std,
            r.onboard,
            r.seed,
            csv_cell(r.estimate_error_m),
            csv_cell(r.converged_at_s),
            r.success
        ));
    }
    out
}

/// One run of a sweep over the communication range.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RangeRun {
    /// Communication range, metres (None: unlimited).
    pub range_m: Option<f64>,
    /// When every robot was within the tolerance of its own (range-limited) centroid.
    pub converged_at_s: Option<f64>,
    /// Final coverage cost H over the whole region (full Voronoi cells).
    pub final_cost_h: f64,
    /// Mean distance of the swarm's mean position from the light, metres.
    pub mean_tracking_error_m: f64,
    /// Smallest distance between two robots during the run, metres.
    pub min_pair_distance_m: f64,
}

/// Runs `base` (sync, in-process) with each communication range in `ranges` and without
/// a limit, calling `progress` after each run.
///
/// # Errors
/// [`SweepError`] if a range makes an invalid scenario or a run fails.
pub fn range_sweep(
    base: &ScenarioFile,
    ranges: &[f64],
    mut progress: impl FnMut(),
) -> Result<Vec<RangeRun>, SweepError> {
    let mut runs = Vec::new();
    for range_m in ranges.iter().copied().map(Some).chain([None]) {
        let mut file = base.clone();
        file.parameters.communication_range_m = range_m;
        let scenario = Scenario::from_file(file).map_err(|source| SweepError::Scenario { sensors: 0, source })?;
        let sim = simulate(&scenario, Mode::Sync)?;
        runs.push(RangeRun {
            range_m,
            converged_at_s: sim.converged_at_s,
            final_cost_h: sim.rounds.last().map_or(f64::NAN, |r| r.cost_h),
            mean_tracking_error_m: sim.mean_tracking_error,
            min_pair_distance_m: sim.min_pair_distance,
        });
        progress();
    }
    Ok(runs)
}

/// The range runs as CSV (header first; an empty range is unlimited).
pub fn range_csv(runs: &[RangeRun]) -> String {
    let mut out = String::from("range_m,converged_at_s,final_cost_h,mean_tracking_error_m,min_pair_distance_m\n");
    for r in runs {
        out.push_str(&format!(
            "{},{},{},{},{}\n",
            csv_cell(r.range_m),
            csv_cell(r.converged_at_s),
            r.final_cost_h,
            r.mean_tracking_error_m,
            r.min_pair_distance_m
        ));
    }
    out
}

/// An optional number as a CSV cell: empty when absent.
fn csv_cell(v: Option<f64>) -> String {
    v.map_or(String::new(), |v| v.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn r(sensors: u32, onboard: bool, success: bool) -> SweepRun {
        SweepRun {
            sensors,
            noise_std: 0.0,
            onboard,
            seed: 0,
            estimate_error_m: success.then_some(0.0),
            converged_at_s: success.then_some(5.0),
            success,
        }
    }

    #[test]
    fn a_range_limited_paper_swarm_converges_and_a_long_range_is_unlimited() {
        let base = Scenario::load_file("paper").unwrap();
        let runs = range_sweep(&base, &[0.5, 2.0], || {}).unwrap();
        assert_eq!(runs.len(), 3);
        assert_eq!(runs[2].range_m, None);
        assert!(runs.iter().all(|r| r.converged_at_s.is_some()), "{runs:?}");
        // Robots 0.5 m apart still hear each other at 2 m: the run is the unlimited one (to
        // rounding: a range-limited cell is clipped from the range disk, not the region).
        assert!((runs[1].final_cost_h - runs[2].final_cost_h).abs() <= 1e-9 * runs[2].final_cost_h, "{runs:?}");
        // At 0.5 m the cells are cut to disks of 0.25 m: the swarm ends elsewhere, and
        // covers the region worse (H over full cells is higher).
        assert!(runs[0].final_cost_h > runs[2].final_cost_h, "{runs:?}");
        assert_eq!(range_csv(&runs).lines().count(), 4);
    }

    #[test]
    fn the_least_count_is_where_success_holds_from_there_on() {
        let runs = [r(1, false, false), r(2, false, true), r(3, false, false), r(4, false, true), r(5, false, true)];
        let l = lines(&runs);
        assert_eq!(l.len(), 1);
        assert_eq!(l[0].least_sensors, Some(4), "3 failed, so 2 does not count");
        assert_eq!(l[0].success_rate[1], (2, 1.0));
        let none = lines(&[r(1, true, true), r(2, true, false)]);
        assert_eq!(none[0].least_sensors, None);
    }

    #[test]
    fn onboard_readings_lower_the_least_sensor_count_on_the_paper_scenario() {
        let mut base = Scenario::load_file("paper").unwrap();
        base.parameters.estimator = robot::estimation::Estimator::global();
        let runs = run(&base, 1..=4, &[0.0], 1, || {}).unwrap();
        let l = lines(&runs);
        let without = l.iter().find(|l| !l.onboard).unwrap().least_sensors;
        let with = l.iter().find(|l| l.onboard).unwrap().least_sensors;
        // Three static sensors determine the light; two plus a robot's own reading do too.
        assert_eq!((without, with), (Some(3), Some(2)), "{l:?}");
        assert!(csv(&runs).lines().count() == runs.len() + 1);
    }
}
