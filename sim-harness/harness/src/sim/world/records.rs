//! The records of a node-engine run, built from what the nodes did: sync rounds at body
//! time `round * retarget-period-s`, async updates at the virtual time they ran.

use robot::config::Mode;
use robot::control::BodyState;
use robot::geometry::Point;
use robot::node::{Node, NodeEvent};

use super::{RoundPart, World, WorldRun};
use crate::sim::{
    CellRecord, Proximity, ResidualMax, RoundRecord, StepRecord, TracePlan, mean_position, swarm_cost_h, swarm_metrics,
};

impl World<'_> {
    /// Keeps what robot `i`'s event says for the records.
    pub(super) fn record(&mut self, t_s: f64, i: usize, event: &NodeEvent) {
        let NodeEvent::Retargeted { stamp, from, path, retarget, .. } = event else { return };
        let dt = self.scenario.file.parameters.dt_s;
        let period = self.scenario.file.parameters.retarget_period_s;
        // Sync: body time of the round's start; async: the update's virtual time.
        let t0 = match self.mode {
            Mode::Sync => stamp.saturating_sub(1) as f64 * period,
            Mode::Async => t_s,
        };
        let target = retarget.target.point();
        let r = &mut self.robots[i];
        // A jump (rejoin) or restart leaves a gap: the body stood where it was.
        r.timeline.push((t0, *from, target));
        for (k, b) in path.iter().enumerate() {
            r.timeline.push((t0 + (k + 1) as f64 * dt, *b, target));
        }
        let estimate = retarget.light.estimate().map(|e| e.position);
        if let Some(e) = estimate {
            r.estimates.push((t_s, e));
        }
        // A sync joiner enters the swarm's round, which may have started (in body time)
        // before its join time: the trace starts at the join, and so do its cells and its
        // part in the round metrics.
        if !self.scenario.lifetimes[i].alive_at(t0) {
            return;
        }
        if self.record_cells {
            self.sim.cells.push(CellRecord {
                t_s: t0,
                robot: i as u32,
                position: from.position,
                target,
                cell: retarget.cell.vertices().to_vec(),
                estimate,
            });
        }
        if self.mode == Mode::Sync {
            self.round_parts.entry(stamp.saturating_sub(1)).or_default().push(RoundPart {
                robot: i as u32,
                cost: retarget.cost,
                residual_m: (target - from.position).norm(),
                tolerance_m: self.scenario.tolerance_in(&retarget.cell),
                fallback: !matches!(retarget.target, robot::density::CellTarget::Centroid(_)),
                position: from.position,
                estimate,
            });
        }
    }

    /// The state of robot `i` at virtual time `t_s` (its latest recorded state at or
    /// before), if it was running then.
    fn state_at(&self, i: usize, t_s: f64) -> Option<(BodyState, Point)> {
        let life = self.scenario.lifetimes[i];
        if !life.alive_at(t_s) {
            return None;
        }
        let tl = &self.robots[i].timeline;
        let k = tl.partition_point(|(t, _, _)| *t <= t_s + 1e-9);
        (k > 0).then(|| (tl[k - 1].1, tl[k - 1].2))
    }

    pub(super) fn finish(mut self) -> WorldRun {
        let scenario = self.scenario;
        let dt = scenario.file.parameters.dt_s;
        let steps = scenario.steps;
        let n = self.robots.len();
        for r in &mut self.robots {
            r.timeline.sort_by(|a, b| a.0.total_cmp(&b.0));
        }
        let mut proximity = Proximity::new(scenario.file.parameters.robot_radius_m);
        let (mut tracking_sum, mut tracking_samples) = (0.0, 0_u64);
        let trace = TracePlan::of(scenario);
        self.sim.trace = trace;
        for step in 0..=steps {
            let t = f64::from(step) * dt;
            let (light, _) = scenario.light_path.state_at(t);
            let mut positions = Vec::with_capacity(n);
            let traced = trace.keeps_step(step, steps, scenario.steps_per_retarget);
            for i in 0..n {
                if let Some((b, target)) = self.state_at(i, t) {
                    positions.push((i as u32, b.position));
                    if traced && trace.keeps_robot(i as u32) {
                        self.sim.steps.push(StepRecord::of(t, i as u32, &b, target));
                    }
                }
            }
            proximity.observe(&positions);
            if let Some(mean) = mean_position(&positions) {
                tracking_sum += (mean - light).norm();
                tracking_samples += 1;
            }
        }
        self.sim.mean_tracking_error = tracking_sum / tracking_samples.max(1) as f64;
        self.sim.min_pair_distance = proximity.min_pair_distance;
        self.sim.contacts = proximity.contacts;
        let period = scenario.file.parameters.retarget_period_s;
        match self.mode {
            Mode::Sync => {
                for (&k, parts) in &self.round_parts {
                    let t = k as f64 * period;
                    if t > scenario.file.duration_s - period + 1e-9 {
                        continue;
                    }
                    let (light, _) = scenario.light_path.state_at(t);
                    let positions: Vec<(u32, Point)> = parts.iter().map(|p| (p.robot, p.position)).collect();
                    let estimate = parts.iter().min_by_key(|p| p.robot).and_then(|p| p.estimate);
                    let mut cost = parts.iter().map(|p| p.cost).sum::<f64>();
                    if scenario.file.parameters.communication_range_m.is_some()
                        || scenario.file.parameters.buffered_cells
                    {
                        // The robots' own cells are range-limited or buffered: H is the
                        // coverage of the whole region, over full cells.
                        cost = swarm_cost_h(scenario, &positions, estimate);
                    }
                    let mut residual = ResidualMax::default();
                    for p in parts {
                        residual.add(p.residual_m, p.tolerance_m);
                    }
                    let fallbacks = parts.iter().filter(|p| p.fallback).count() as u32;
                    self.sim.rounds.push(RoundRecord::at(
                        t,
                        cost,
                        residual,
                        light,
                        estimate,
                        fallbacks,
                        mean_position(&positions),
                    ));
                }
            }
            Mode::Async => {
                let rounds = scenario.sync_rounds();
                for k in 0..rounds {
                    let t = k as f64 * period;
                    let (light, _) = scenario.light_path.state_at(t);
                    let positions: Vec<(u32, Point)> =
                        (0..n).filter_map(|i| self.state_at(i, t).map(|(b, _)| (i as u32, b.position))).collect();
                    let estimate = positions.first().and_then(|&(i, _)| {
                        let e = &self.robots[i as usize].estimates;
                        let k = e.partition_point(|(te, _)| *te <= t + 1e-9);
                        (k > 0).then(|| e[k - 1].1)
                    });
                    let (cost, residual, fallbacks) = swarm_metrics(scenario, &positions, estimate);
                    self.sim.rounds.push(RoundRecord::at(
                        t,
                        cost,
                        residual,
                        light,
                        estimate,
                        fallbacks,
                        mean_position(&positions),
                    ));
                }
            }
        }
        self.sim.mark_convergence(scenario.settled_from_s());
        let end = f64::from(steps) * dt;
        self.sim.light_true_final = scenario.light_path.state_at(end).0;
        self.sim.final_positions = (0..n)
            .map(|i| {
                let tl = &self.robots[i].timeline;
                let k = tl.partition_point(|(t, _, _)| *t <= end + 1e-9);
                if k > 0 { tl[k - 1].1.position } else { scenario.robots[i] }
            })
            .collect();
        let reporter = (0..n).find(|&i| scenario.lifetimes[i].alive_at(end));
        self.sim.light_estimate_final = reporter
            .and_then(|i| self.robots[i].node.as_ref())
            .and_then(|node| node.core().light_estimate())
            .map(|e| e.position);
        let mut reports = Vec::with_capacity(n);
        for r in &self.robots {
            let report = r.node.as_ref().map(Node::report);
            if let Some(rep) = &report {
                self.sim.rejections = self.sim.rejections + rep.core;
                self.sim.refusals = self.sim.refusals + rep.refused;
            }
            reports.push(report);
        }
        WorldRun {
            simulation: self.sim,
            frames_published: self.net.published,
            frames_lost: self.net.lost,
            frames_refused: self.net.refused,
            reports,
        }
    }
}
