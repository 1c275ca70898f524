//! Whom a robot hears: every robot (no communication range), or only the robots near it.
//!
//! With a communication range `R` a robot's (range-limited) cell depends only on the
//! robots within `R` of it, so it needs to hear only those. The set is found and kept as
//! follows:
//!
//! - **Tiles.** The region's bounding box is cut into square tiles of side
//!   [`Neighbourhood::tile_m`] = `R + 2 m`, where the margin `m` = [`MARGIN_OF_RANGE`] `* R`.
//!   A robot publishes a [`BeaconMsg`] on its tile's topic when it starts, whenever it
//!   has moved [`BEACON_STEP_OF_RANGE`] `* R` since its last, and at least every
//!   heartbeat period (a quarter of the peer timeout, [`super::barrier::BarrierParams::heartbeat_s`])
//!   with a pose (a tile's late subscriber also gets every robot's
//!   last beacon as the topic's history), and it hears the beacons of
//!   the 3 x 3 tiles around its own: every robot within `1.75 R` of it (a robot keeps
//!   its tile until it is [`TILE_SLACK_OF_RANGE`] `* R` beyond it, so one at rest on an
//!   edge does not swap tiles every round). A robot that leaves a tile drops its
//!   publisher there ([`Output::Unadvertise`]), so a tile's history holds the robots in
//!   it, not every robot that ever crossed it, and beacons on its new tile in the same
//!   step. A beacon wakes nobody ([`Wake::Polled`]): its hearers take it with their next
//!   wake-up, a pose or their own timer, within the transport's polled-topic look
//!   (20 ms); woken, every beacon of the robots in the nine tiles around a robot would
//!   cost it a notification to read.
//! - **Hearing.** A robot whose beacon or pose puts it within the listen radius
//!   `R + m` ([`listen_radius_m`]) of this robot, now or after this robot moved, is
//!   subscribed (its own topic: poses, Join, Leave); one whose latest position is beyond
//!   `R + 2 m` is unsubscribed and forgotten. The gap
//!   between the two radii keeps a robot at the edge from being subscribed and
//!   unsubscribed every round.
//! - **Exactness.** A robot outside the listen radius is at least `m` farther than `R`:
//!   its last beacon is at most `R/8` from it, so it cannot shape the cell before the
//!   two robots have closed `m - R/8` more, and long before that a beacon, or this
//!   robot's own move, has made it a neighbour. The sync barrier waits for the
//!   round-`k` poses of every robot heard, so the poses a round is computed from are the
//!   ones a global barrier would have used for every robot within `R`: the cells, and so
//!   the run, are the global barrier's. A neighbour first heard with a pose two or more
//!   rounds past the one it was needed for is counted ([`super::NodeReport::late_neighbours`]).
//!
//! Without a range every robot can shape every cell: a robot hears every robot of the
//! roster (ids below `max-robots`), as a global barrier does.

use std::collections::{BTreeMap, BTreeSet};

use bus_schema::message::{BeaconMsg, Message, Stamp};
use bus_schema::topic::TopicKind;

use crate::geometry::{ConvexPolygon, Point};
use crate::node::{Now, Output, Wake};

/// The margin of the listen radius over the communication range, as a fraction of the
/// range: a robot is heard from `range * (1 + MARGIN_OF_RANGE)` on, and forgotten beyond
/// `range * (1 + 2 MARGIN_OF_RANGE)`. Robots move about a hundredth of a metre per round
/// in the shipped scenarios; half the range is many rounds of motion.
pub const MARGIN_OF_RANGE: f64 = 0.5;

/// How far a robot moves between two of its beacons, as a fraction of the range: its
/// hearers know where it is to within an eighth of the range, well inside the margin.
pub const BEACON_STEP_OF_RANGE: f64 = 0.125;

/// How far beyond its tile's edge a robot may be before it moves to the next tile, as
/// a fraction of the range. The 3 x 3 tiles around a robot then cover every point within
/// `2R - R/8` of it, and a beacon's tile holds a point within `R/8` of the robot: every
/// robot within `2R - R/4 = 1.75 R` has its beacon heard, more than the listen radius
/// plus a beacon's staleness (`1.5 R + R/8`).
pub const TILE_SLACK_OF_RANGE: f64 = 0.125;

/// The radius within which a robot with communication range `range_m` hears the others,
/// metres: the robots a robot waits for at the start are the ones within it.
#[must_use]
pub fn listen_radius_m(range_m: f64) -> f64 {
    range_m * (1.0 + MARGIN_OF_RANGE)
}

/// The radius beyond which a heard robot is forgotten, metres.
fn forget_radius_m(range_m: f64) -> f64 {
    range_m * (1.0 + 2.0 * MARGIN_OF_RANGE)
}

/// The tiles of a region's bounding box.
#[derive(Debug, Clone, Copy, PartialEq)]
struct TileGrid {
    origin: Point,
    side_m: f64,
    columns: u32,
    rows: u32,
}

impl TileGrid {
    fn new(region: &ConvexPolygon, side_m: f64) -> Self {
        let (mut lo, mut hi) =
            (Point::new(f64::INFINITY, f64::INFINITY), Point::new(f64::NEG_INFINITY, f64::NEG_INFINITY));
        for v in region.vertices() {
            lo = Point::new(lo.x.min(v.x), lo.y.min(v.y));
            hi = Point::new(hi.x.max(v.x), hi.y.max(v.y));
        }
        // Saturating float-to-int: a region absurdly larger than the range gets the most
        // tiles a u32 counts.
        let count = |extent: f64| ((extent / side_m).ceil() as u32).max(1);
        Self { origin: lo, side_m, columns: count(hi.x - lo.x), rows: count(hi.y - lo.y) }
    }

    /// The tile holding `p` (clamped to the grid: a point on the far edge is in the last).
    fn of(&self, p: Point) -> [u32; 2] {
        let index = |v: f64, o: f64, n: u32| (((v - o) / self.side_m).floor().max(0.0) as u32).min(n - 1);
        [index(p.x, self.origin.x, self.columns), index(p.y, self.origin.y, self.rows)]
    }

    /// Whether `p` lies within `slack_m` of `tile`.
    fn near(&self, tile: [u32; 2], p: Point, slack_m: f64) -> bool {
        let lo = |i: u32, o: f64| o + f64::from(i) * self.side_m - slack_m;
        let hi = |i: u32, o: f64| o + f64::from(i + 1) * self.side_m + slack_m;
        (lo(tile[0], self.origin.x)..=hi(tile[0], self.origin.x)).contains(&p.x)
            && (lo(tile[1], self.origin.y)..=hi(tile[1], self.origin.y)).contains(&p.y)
    }

    /// The tile and its (up to eight) neighbours.
    fn around(&self, [c, r]: [u32; 2]) -> BTreeSet<[u32; 2]> {
        let span = |v: u32, n: u32| v.saturating_sub(1)..=(v + 1).min(n - 1);
        span(c, self.columns).flat_map(|c| span(r, self.rows).map(move |r| [c, r])).collect()
    }
}

#[derive(Debug, Clone, Copy)]
struct Heard {
    position: Point,
    posed: bool,
}

/// The robots one robot hears (see the module docs).
#[derive(Debug, Clone)]
pub struct Neighbourhood {
    range_m: f64,
    grid: TileGrid,
    own_tile: [u32; 2],
    tiles: BTreeSet<[u32; 2]>,
    /// The robots subscribed: their latest position, and whether a pose of theirs came.
    heard: BTreeMap<u32, Heard>,
    /// The robots known from beacons of the tiles heard but not subscribed: where their
    /// latest beacon put them, and its tile.
    seen: BTreeMap<u32, (Point, [u32; 2])>,
    /// Where this robot's last beacon put it, and when (monotonic seconds).
    beaconed_at: Option<(Point, f64)>,
    /// Longest time between two beacons of this robot, seconds: a beacon lost, or a late
    /// subscriber that missed a tile's history, costs discovery at most this long, as a
    /// lost pose costs at most a heartbeat.
    refresh_s: f64,
}

impl Neighbourhood {
    /// The neighbourhood of a robot at `at` in `region` with communication range
    /// `range_m` (positive), beaconing at least every `refresh_s`, and the subscriptions
    /// to its tiles.
    #[must_use]
    pub fn new(range_m: f64, region: &ConvexPolygon, at: Point, refresh_s: f64) -> (Self, Vec<Output>) {
        let grid = TileGrid::new(region, forget_radius_m(range_m));
        let mut n = Self {
            range_m,
            grid,
            own_tile: grid.of(at),
            tiles: BTreeSet::new(),
            heard: BTreeMap::new(),
            seen: BTreeMap::new(),
            beaconed_at: None,
            refresh_s,
        };
        let outputs = n.retile(at);
        (n, outputs)
    }

    /// The side of a tile, metres.
    #[must_use]
    pub fn tile_m(&self) -> f64 {
        self.grid.side_m
    }

    /// The communication range, metres.
    #[must_use]
    pub fn range_m(&self) -> f64 {
        self.range_m
    }

    /// Whether robot `id` is heard.
    #[must_use]
    pub fn hears(&self, id: u32) -> bool {
        self.heard.contains_key(&id)
    }

    /// The robots heard, ascending.
    pub fn heard(&self) -> impl Iterator<Item = u32> + '_ {
        self.heard.keys().copied()
    }

    /// The tiles whose beacons are heard.
    pub fn tiles(&self) -> impl Iterator<Item = [u32; 2]> + '_ {
        self.tiles.iter().copied()
    }

    /// Robot `id`'s beacon put it at `position` while this robot is at `me`: subscribes
    /// to it when it is within the listen radius, else keeps it in mind (this robot may
    /// come near it later).
    pub fn saw(&mut self, id: u32, position: Point, me: Point) -> Option<Output> {
        if let Some(h) = self.heard.get_mut(&id) {
            h.position = position;
            return None;
        }
        if (position - me).norm() > listen_radius_m(self.range_m) {
            self.seen.insert(id, (position, self.grid.of(position)));
            return None;
        }
        self.seen.remove(&id);
        self.heard.insert(id, Heard { position, posed: false });
        Some(Output::Subscribe { topic: TopicKind::Robot { robot_id: id }, wake: Wake::OnArrival })
    }

    /// The beacon of robot `id` at `position` with `stamp`, if one is due: the first, then
    /// whenever the robot has moved [`BEACON_STEP_OF_RANGE`] of the range since its last,
    /// and at least every refresh period (a robot that subscribes to its tile later
    /// also gets its last beacon as the topic's history, where the transport keeps one).
    pub fn beacon_due(&mut self, id: u32, stamp: Stamp, position: Point, now: Now) -> Option<Message> {
        let step = BEACON_STEP_OF_RANGE * self.range_m;
        if self.beaconed_at.is_some_and(|(b, at_s)| (position - b).norm() < step && now.mono_s < at_s + self.refresh_s)
        {
            return None;
        }
        self.beaconed_at = Some((position, now.mono_s));
        Some(self.beacon(id, stamp, position, now.wall_ns()))
    }

    /// A pose of robot `id` at `position` came: whether it is the first since it was
    /// subscribed (`None` if it is not heard).
    pub fn posed(&mut self, id: u32, position: Point) -> Option<bool> {
        let h = self.heard.get_mut(&id)?;
        h.position = position;
        Some(!std::mem::replace(&mut h.posed, true))
    }

    /// This robot is now at `me`: follows its tile, and unsubscribes from the robots now
    /// beyond the forget radius. Returns the outputs and the ids forgotten.
    pub fn moved(&mut self, me: Point) -> (Vec<Output>, Vec<u32>) {
        let mut outputs = self.retile(me);
        let near = listen_radius_m(self.range_m);
        let come: Vec<(u32, Point)> =
            self.seen.iter().filter(|(_, (p, _))| (*p - me).norm() <= near).map(|(id, (p, _))| (*id, *p)).collect();
        for (id, position) in come {
            self.seen.remove(&id);
            self.heard.insert(id, Heard { position, posed: false });
            outputs.push(Output::Subscribe { topic: TopicKind::Robot { robot_id: id }, wake: Wake::OnArrival });
        }
        let far = forget_radius_m(self.range_m);
        let gone: Vec<u32> =
            self.heard.iter().filter(|(_, h)| (h.position - me).norm() > far).map(|(id, _)| *id).collect();
        for id in &gone {
            self.heard.remove(id);
            outputs.push(Output::Unsubscribe(TopicKind::Robot { robot_id: *id }));
        }
        (outputs, gone)
    }

    /// The beacon of robot `id` at `position` with `stamp`, on its tile.
    #[must_use]
    pub fn beacon(&self, id: u32, stamp: Stamp, position: Point, timestamp_ns: u64) -> Message {
        Message::Beacon(BeaconMsg {
            robot_id: id,
            tile: self.own_tile,
            stamp,
            position: [position.x, position.y],
            reach_m: listen_radius_m(self.range_m),
            timestamp_ns,
        })
    }

    fn retile(&mut self, me: Point) -> Vec<Output> {
        // A robot keeps its tile until it is an eighth of the range beyond it, so one at
        // rest on a tile's edge does not swap tiles (and nine subscriptions) every round.
        let mut outputs = Vec::new();
        if !self.grid.near(self.own_tile, me, TILE_SLACK_OF_RANGE * self.range_m) {
            // Its beacons leave the old tile's history, and one is due on the new tile.
            let [column, row] = std::mem::replace(&mut self.own_tile, self.grid.of(me));
            if self.beaconed_at.is_some() {
                outputs.push(Output::Unadvertise(TopicKind::Tile { column, row }));
                self.beaconed_at = None;
            }
        }
        let wanted = self.grid.around(self.own_tile);
        for &[column, row] in wanted.difference(&self.tiles) {
            outputs.push(Output::Subscribe { topic: TopicKind::Tile { column, row }, wake: Wake::Polled });
        }
        for &[column, row] in self.tiles.difference(&wanted) {
            outputs.push(Output::Unsubscribe(TopicKind::Tile { column, row }));
        }
        self.seen.retain(|_, (_, tile)| wanted.contains(tile));
        self.tiles = wanted;
        outputs
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit() -> ConvexPolygon {
        ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).unwrap()
    }

    fn subscribed_tiles(outputs: &[Output]) -> Vec<[u32; 2]> {
        outputs
            .iter()
            .filter_map(|o| match o {
                Output::Subscribe { topic: TopicKind::Tile { column, row }, .. } => Some([*column, *row]),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn a_robot_hears_the_three_by_three_tiles_around_its_own() {
        // Range 0.1: tiles of 0.2 m, a 5 x 5 grid.
        let (n, out) = Neighbourhood::new(0.1, &unit(), Point::new(0.5, 0.5), 0.5);
        assert!((n.tile_m() - 0.2).abs() < 1e-12);
        let tiles = subscribed_tiles(&out);
        assert_eq!(tiles.len(), 9);
        assert!(tiles.contains(&[1, 1]) && tiles.contains(&[3, 3]) && !tiles.contains(&[4, 4]));
        // In a corner: four tiles; on the far edge the last tile holds the point.
        let (_, out) = Neighbourhood::new(0.1, &unit(), Point::new(1.0, 1.0), 0.5);
        assert_eq!(subscribed_tiles(&out), vec![[3, 3], [3, 4], [4, 3], [4, 4]]);
    }

    #[test]
    fn every_robot_within_a_tile_side_has_its_beacon_in_a_heard_tile() {
        let (me, _) = Neighbourhood::new(0.13, &unit(), Point::new(0.41, 0.37), 0.5);
        let side = me.tile_m();
        for k in 0..64 {
            let a = f64::from(k) * std::f64::consts::TAU / 64.0;
            let p = Point::new(0.41 + 0.999 * side * a.cos(), 0.37 + 0.999 * side * a.sin());
            if !unit().contains(p) {
                continue;
            }
            let (other, _) = Neighbourhood::new(0.13, &unit(), p, 0.5);
            let Message::Beacon(b) = other.beacon(1, Stamp::Round(0), p, 0) else { unreachable!() };
            assert!(me.tiles().any(|t| t == b.tile), "beacon of {p:?} on {:?}", b.tile);
        }
    }

    #[test]
    fn robots_are_heard_inside_the_listen_radius_and_forgotten_beyond_the_forget_radius() {
        let me = Point::new(0.5, 0.5);
        let (mut n, _) = Neighbourhood::new(0.2, &unit(), me, 0.5);
        // Listen radius 0.3, forget radius 0.4.
        assert_eq!(n.saw(1, Point::new(0.85, 0.5), me), None);
        assert!(matches!(n.saw(1, Point::new(0.79, 0.5), me), Some(Output::Subscribe { .. })));
        assert!(n.hears(1));
        assert_eq!(n.posed(1, Point::new(0.79, 0.5)), Some(true));
        assert_eq!(n.posed(1, Point::new(0.79, 0.5)), Some(false));
        assert_eq!(n.posed(2, Point::new(0.79, 0.5)), None);
        // Between the radii it stays heard.
        assert_eq!(n.saw(1, Point::new(0.88, 0.5), me), None);
        assert_eq!(n.moved(me).1, Vec::<u32>::new());
        n.saw(1, Point::new(0.91, 0.5), me);
        let (out, gone) = n.moved(me);
        assert_eq!(gone, vec![1]);
        assert!(out.contains(&Output::Unsubscribe(TopicKind::Robot { robot_id: 1 })));
        assert!(!n.hears(1));
    }

    #[test]
    fn moving_to_another_tile_swaps_the_tiles_heard() {
        let (mut n, _) = Neighbourhood::new(0.1, &unit(), Point::new(0.1, 0.1), 0.5);
        let (out, _) = n.moved(Point::new(0.5, 0.1));
        assert_eq!(subscribed_tiles(&out), vec![[2, 0], [2, 1], [3, 0], [3, 1]]);
        assert!(out.contains(&Output::Unsubscribe(TopicKind::Tile { column: 0, row: 0 })));
        assert!(out.contains(&Output::Unsubscribe(TopicKind::Tile { column: 0, row: 1 })));
        let Message::Beacon(b) = n.beacon(0, Stamp::Round(3), Point::new(0.5, 0.1), 7) else { unreachable!() };
        assert_eq!(b.tile, [2, 0]);
    }

    #[test]
    fn a_robot_at_rest_beacons_again_once_its_refresh_period_has_passed() {
        let (t, at) = (Now::at, Point::new(0.3, 0.3));
        for refresh_s in [0.5, 5.0] {
            let (mut n, _) = Neighbourhood::new(0.1, &unit(), at, refresh_s);
            assert!(n.beacon_due(0, Stamp::Round(1), at, t(10.0)).is_some());
            assert!(n.beacon_due(0, Stamp::Round(2), at, t(10.0 + 0.9 * refresh_s)).is_none());
            assert!(n.beacon_due(0, Stamp::Round(3), at, t(10.0 + refresh_s)).is_some(), "{refresh_s}");
            // Counted from the last beacon, not from the first.
            assert!(n.beacon_due(0, Stamp::Round(4), at, t(10.0 + 1.5 * refresh_s)).is_none());
        }
    }

    #[test]
    fn a_robot_leaving_a_tile_drops_its_beacons_there_and_beacons_on_the_new_one() {
        let t = Now::at;
        let (mut n, _) = Neighbourhood::new(0.1, &unit(), Point::new(0.1, 0.1), 0.5);
        // Before its first beacon a robot has nothing on its tile to take back.
        let (out, _) = n.moved(Point::new(0.3, 0.1));
        assert!(!out.iter().any(|o| matches!(o, Output::Unadvertise(_))), "{out:?}");
        assert!(n.beacon_due(0, Stamp::Round(1), Point::new(0.3, 0.1), t(0.0)).is_some());
        assert!(n.beacon_due(0, Stamp::Round(2), Point::new(0.3, 0.1), t(0.1)).is_none());
        // Within the slack of tile [1, 0] it keeps it.
        let (out, _) = n.moved(Point::new(0.405, 0.1));
        assert!(out.is_empty(), "{out:?}");
        assert!(n.beacon_due(0, Stamp::Round(3), Point::new(0.405, 0.1), t(0.15)).is_some());
        // 8.5 mm on it crosses the slack into tile [2, 0]: a step too short for a beacon
        // (12.5 mm), but its beacons are now due on the new tile and gone from the old.
        let (out, _) = n.moved(Point::new(0.4135, 0.1));
        assert_eq!(out.iter().filter(|o| matches!(o, Output::Unadvertise(_))).count(), 1, "{out:?}");
        assert!(out.contains(&Output::Unadvertise(TopicKind::Tile { column: 1, row: 0 })));
        let Some(Message::Beacon(b)) = n.beacon_due(0, Stamp::Round(4), Point::new(0.4135, 0.1), t(0.2)) else {
            panic!("no beacon on the new tile")
        };
        assert_eq!(b.tile, [2, 0]);
        // Rocking back inside the slack changes nothing.
        let (out, _) = n.moved(Point::new(0.395, 0.1));
        assert!(out.is_empty(), "{out:?}");
    }

    #[test]
    fn a_robot_seen_far_is_heard_once_this_robot_comes_near_it() {
        // Range 0.2: listen 0.3. Robot 1 at rest 0.35 away beaconed once.
        let (mut n, _) = Neighbourhood::new(0.2, &unit(), Point::new(0.2, 0.5), 0.5);
        assert_eq!(n.saw(1, Point::new(0.55, 0.5), Point::new(0.2, 0.5)), None);
        assert!(!n.hears(1));
        let (out, _) = n.moved(Point::new(0.3, 0.5));
        assert!(out.contains(&Output::Subscribe { topic: TopicKind::Robot { robot_id: 1 }, wake: Wake::OnArrival }));
        assert!(n.hears(1));
    }

    #[test]
    fn a_beacon_is_due_at_the_start_and_after_an_eighth_of_the_range() {
        let (mut n, _) = Neighbourhood::new(0.2, &unit(), Point::new(0.5, 0.5), 0.5);
        let at = |x: f64| Point::new(x, 0.5);
        let t = Now::at;
        assert!(n.beacon_due(0, Stamp::Round(0), at(0.5), t(0.0)).is_some());
        assert!(n.beacon_due(0, Stamp::Round(1), at(0.5), t(0.1)).is_none(), "at rest: none");
        assert!(n.beacon_due(0, Stamp::Round(2), at(0.524), t(0.2)).is_none());
        assert!(n.beacon_due(0, Stamp::Round(3), at(0.526), t(0.3)).is_some(), "0.026 m from the last one");
        assert!(n.beacon_due(0, Stamp::Round(4), at(0.526), t(0.7)).is_none());
        assert!(n.beacon_due(0, Stamp::Round(5), at(0.526), t(0.8)).is_some(), "0.5 s since the last one");
    }

    #[test]
    fn a_robot_rocking_on_a_tile_edge_keeps_its_tiles() {
        // Range 0.1: tiles of 0.2 m, slack 0.0125 m. The edge x = 0.4.
        let (mut n, _) = Neighbourhood::new(0.1, &unit(), Point::new(0.39, 0.5), 0.5);
        for k in 0..10 {
            let x = if k % 2 == 0 { 0.41 } else { 0.39 };
            let (out, _) = n.moved(Point::new(x, 0.5));
            assert!(out.is_empty(), "{out:?}");
        }
        let (out, _) = n.moved(Point::new(0.42, 0.5));
        assert_eq!(subscribed_tiles(&out), vec![[3, 1], [3, 2], [3, 3]]);
    }
}
