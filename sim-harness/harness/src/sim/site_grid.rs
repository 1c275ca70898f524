//! The instant's robots binned on a uniform grid: nearest-first neighbours and the
//! robots within a distance, for the lockstep engine and the swarm's metrics.
//!
//! A swarm is spread roughly evenly over its region, so square bins of a few robots each
//! answer a cell's question (its nearest dozen neighbours) from the few bins about it.
//! The bins are one sorted array (a counting sort by bin, O(N) to build), and a query
//! loads rings of bins around the query point, emitting a loaded robot as soon as no
//! unloaded bin can hold a nearer one: no tree to walk and no heap per query.

use robot::geometry::{Point, Site};
use std::borrow::BorrowMut;

use rayon::prelude::*;

/// Robots per bin a grid for nearest-first queries aims at (on average, over the robots'
/// bounding box): a cell's dozen nearest come from the few rings about its bin, each
/// ring's robots sorted apart (measured: one robot per bin takes 12 % fewer instructions
/// a cell than two, and no more than a half).
pub const SITES_PER_BIN: f64 = 1.0;

/// From this many robots a pass over them runs on every core; below, handing the work to
/// rayon's pool costs more than it saves (a 4-robot lockstep run took 2.7 times as long).
pub const PARALLEL_FROM: usize = 10_000;

/// Robots binned by position. Robots whose position is not finite are left out (they
/// are no robot's place).
#[derive(Debug, Clone)]
pub struct SiteGrid {
    /// Lower-left corner of bin (0, 0).
    origin: Point,
    /// A bin's side, metres.
    side: f64,
    columns: usize,
    rows: usize,
    /// Bin `b`'s robots are `sites[starts[b]..starts[b + 1]]`; bins in row-major order.
    starts: Vec<u32>,
    sites: Vec<Site>,
    /// Buffers for [`SiteGrid::rebin`]: each position's bin, each bin's next free place.
    bins: Vec<u32>,
    next: Vec<u32>,
}

impl SiteGrid {
    /// Bins `positions` (id, position), [`SITES_PER_BIN`] to a bin.
    #[must_use]
    pub fn new(positions: &[(u32, Point)]) -> Self {
        Self::with_sites_per_bin(positions, SITES_PER_BIN)
    }

    /// Bins `positions` (id, position), about `sites_per_bin` (> 0) to a bin.
    #[must_use]
    pub fn with_sites_per_bin(positions: &[(u32, Point)], sites_per_bin: f64) -> Self {
        let mut grid = Self::empty();
        grid.rebin(positions, sites_per_bin);
        grid
    }

    /// A grid that holds nobody.
    #[must_use]
    pub fn empty() -> Self {
        Self {
            origin: Point::origin(),
            side: 1.0,
            columns: 1,
            rows: 1,
            starts: vec![0, 0],
            sites: Vec::new(),
            bins: Vec::new(),
            next: Vec::new(),
        }
    }

    /// Bins `positions` (id, position) afresh, about `sites_per_bin` (> 0) to a bin, in
    /// this grid's buffers: a grid rebuilt every step allocates nothing once it has
    /// held as many robots.
    pub fn rebin(&mut self, positions: &[(u32, Point)], sites_per_bin: f64) {
        let finite = |p: &Point| p.x.is_finite() && p.y.is_finite();
        // The finite positions' bounding box and count (minima and maxima are exact, so
        // the answer does not depend on how the work is split).
        let join = |(a, b, m): (Point, Point, usize), (c, d, n): (Point, Point, usize)| {
            (Point::new(a.x.min(c.x), a.y.min(c.y)), Point::new(b.x.max(d.x), b.y.max(d.y)), m + n)
        };
        let take = |acc, &(_, p): &(u32, Point)| if finite(&p) { join(acc, (p, p, 1)) } else { acc };
        let none = || (Point::new(f64::INFINITY, f64::INFINITY), Point::new(f64::NEG_INFINITY, f64::NEG_INFINITY), 0);
        let (lo, hi, count) = if positions.len() >= PARALLEL_FROM {
            positions.par_iter().fold(none, take).reduce(none, join)
        } else {
            positions.iter().fold(none(), take)
        };
        let (width, height) = (hi.x - lo.x, hi.y - lo.y);
        let n = count as f64;
        // Bins of sites_per_bin robots on average over the bounding box, and no more bins
        // along a side than robots (a thin box, or a line); one bin for a point, for a box
        // wider than a float can span, and for nobody (as `empty`).
        let side = (width.sqrt() * height.sqrt() * (sites_per_bin / n).sqrt()).max(width.max(height) / n);
        let (side, columns, rows) =
            if count > 0 && width.is_finite() && height.is_finite() && side > 0.0 && side.is_finite() {
                // The same expression as `cell_of`, so the robots at `hi` fall in the last bins.
                (side, (width / side).floor() as usize + 1, (height / side).floor() as usize + 1)
            } else if count > 0 {
                (f64::MAX, 1, 1)
            } else {
                (1.0, 1, 1)
            };
        (self.origin, self.side, self.columns, self.rows) =
            (if count > 0 { lo } else { Point::origin() }, side, columns, rows);
        // A robot's bin, or none for a position that is not finite (it is no robot's place).
        let mut bins = std::mem::take(&mut self.bins);
        let bin = |&(_, p): &(u32, Point)| if finite(&p) { self.bin_of(p) as u32 } else { u32::MAX };
        bins.clear();
        if positions.len() >= PARALLEL_FROM {
            positions.par_iter().map(bin).collect_into_vec(&mut bins);
        } else {
            bins.extend(positions.iter().map(bin));
        }
        self.starts.clear();
        self.starts.resize(columns * rows + 1, 0);
        for &b in bins.iter().filter(|&&b| b != u32::MAX) {
            self.starts[b as usize + 1] += 1;
        }
        for b in 0..columns * rows {
            self.starts[b + 1] += self.starts[b];
        }
        self.sites.clear();
        self.sites.resize(count, Site { id: 0, position: Point::origin() });
        // Each bin's next free place.
        let mut next = std::mem::take(&mut self.next);
        next.clear();
        next.extend_from_slice(&self.starts);
        for (&(id, position), &b) in positions.iter().zip(&bins) {
            if b != u32::MAX {
                let place = &mut next[b as usize];
                self.sites[*place as usize] = Site { id, position };
                *place += 1;
            }
        }
        (self.bins, self.next) = (bins, next);
    }

    /// The robots binned (those with a finite position).
    #[must_use]
    pub fn len(&self) -> usize {
        self.sites.len()
    }

    /// A bin's side, metres.
    #[must_use]
    pub fn side(&self) -> f64 {
        self.side
    }

    /// The robots binned (those with a finite position), bin by bin.
    #[must_use]
    pub fn sites(&self) -> &[Site] {
        &self.sites
    }

    /// No robot binned.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.sites.is_empty()
    }

    /// Column and row of `p`'s bin, kept within one bin of the grid (the bins beyond hold
    /// nobody, and a far point's block of loaded rings then need not contain it).
    fn cell_of(&self, p: Point) -> (i64, i64) {
        let index = |x: f64, count: usize| floor_between(x / self.side, -1.0, count as f64);
        (index(p.x - self.origin.x, self.columns), index(p.y - self.origin.y, self.rows))
    }

    /// The bin of a binned robot's position (in the grid by construction).
    fn bin_of(&self, p: Point) -> usize {
        let (c, r) = self.cell_of(p);
        let c = c.clamp(0, self.columns as i64 - 1) as usize;
        let r = r.clamp(0, self.rows as i64 - 1) as usize;
        r * self.columns + c
    }

    fn bin(&self, column: i64, row: i64) -> &[Site] {
        if column < 0 || row < 0 || column >= self.columns as i64 || row >= self.rows as i64 {
            return &[];
        }
        let b = row as usize * self.columns + column as usize;
        &self.sites[self.starts[b] as usize..self.starts[b + 1] as usize]
    }

    /// Every binned robot, nearest `p` first (equal distances by id), read lazily: what a
    /// Voronoi cell reads, only as far as it needs. Empty for a point that is not finite;
    /// a point more than a bin outside the robots' box loads every bin before the first
    /// robot comes (queries come from the robots themselves).
    #[must_use]
    pub fn nearest(&self, p: Point) -> Nearest<'_, NearestScratch> {
        self.nearest_with(p, NearestScratch::default())
    }

    /// [`SiteGrid::nearest`] in the buffers of `scratch` (`&mut` one a worker reuses, so
    /// a query allocates nothing).
    pub fn nearest_with<S: BorrowMut<NearestScratch>>(&self, p: Point, mut scratch: S) -> Nearest<'_, S> {
        let finite = p.x.is_finite() && p.y.is_finite();
        let (column, row) = if finite { self.cell_of(p) } else { (0, 0) };
        let last_ring = if finite && !self.sites.is_empty() {
            [column, self.columns as i64 - 1 - column, row, self.rows as i64 - 1 - row]
                .into_iter()
                .map(i64::abs)
                .max()
                .unwrap_or(0)
        } else {
            -1
        };
        let buffers = scratch.borrow_mut();
        buffers.pending.clear();
        buffers.ready.clear();
        Nearest { grid: self, p, column, row, ring: 0, last_ring, scratch }
    }

    /// The binned robots within `radius` of `p` (distance `<= radius`), in no order.
    pub fn within(&self, p: Point, radius: f64) -> impl Iterator<Item = Site> + '_ {
        let (c0, r0) = self.cell_of(p - robot::geometry::Vector::new(radius, radius));
        let (c1, r1) = self.cell_of(p + robot::geometry::Vector::new(radius, radius));
        let (c0, c1) = (c0.max(0), c1.min(self.columns as i64 - 1));
        let (r0, r1) = (r0.max(0), r1.min(self.rows as i64 - 1));
        // A negative radius holds nobody.
        let reach = if radius >= 0.0 { radius * radius } else { -1.0 };
        (r0..=r1)
            .flat_map(move |row| (c0..=c1).flat_map(move |column| self.bin(column, row).iter().copied()))
            .filter(move |s| (s.position - p).norm_squared() <= reach)
    }
}

/// `t.floor().clamp(lo, hi) as i64` for integers `lo <= hi` (NaN gives 0, as `as` does),
/// without a call to libm's `floor` (the baseline x86-64 target has no instruction for
/// it): a conversion truncates towards zero, one less below zero where `t` has a fraction.
fn floor_between(t: f64, lo: f64, hi: f64) -> i64 {
    let t = t.clamp(lo, hi);
    let i = t as i64;
    if (i as f64) > t { i - 1 } else { i }
}

/// The rings of bins a nearest-first search loads at once to begin with: a 5 x 5 block
/// of bins of about one robot holds a cell's neighbours among evenly spread robots
/// (they reach about twice the cell's radius, some 1.6 spacings; the block, 2 to 2.5).
const FIRST_BLOCK: i64 = 2;

/// The buffers of a nearest-first search ([`SiteGrid::nearest_with`]).
#[derive(Debug, Default)]
pub struct NearestScratch {
    /// Loaded robots that a robot not yet loaded may be nearer than: (squared distance,
    /// place in the grid's robots), in no order.
    pending: Vec<(f64, u32)>,
    /// Loaded robots nearer than any not yet loaded, farthest first (the next pops off
    /// the end), each as one key that sorts as (distance, id) do: the squared distance's
    /// bits (a distance is >= 0, so its bits order as it does), the id, and the robot's
    /// place in the grid's robots.
    ready: Vec<u128>,
}

/// [`NearestScratch::ready`]'s key of the robot at `place` in `sites`, `d2` from the query.
fn ready_key(d2: f64, sites: &[Site], place: u32) -> u128 {
    (u128::from(d2.to_bits()) << 64) | (u128::from(sites[place as usize].id) << 32) | u128::from(place)
}

/// [`SiteGrid::nearest`]'s iterator, its buffers in `S` (owned, or borrowed).
#[derive(Debug)]
pub struct Nearest<'a, S> {
    grid: &'a SiteGrid,
    p: Point,
    column: i64,
    row: i64,
    /// The next ring of bins to load (Chebyshev distance from the query's bin).
    ring: i64,
    /// The last ring that holds a bin of the grid (-1: none).
    last_ring: i64,
    scratch: S,
}

impl SiteGrid {
    /// Squared distance from `p` (in bin `(column, row)`) out of the block of rings
    /// `0..=k` about that bin: no robot outside the block is nearer. Infinite once the
    /// block covers the grid.
    fn block_reach_squared(&self, p: Point, column: i64, row: i64, k: i64, last_ring: i64) -> f64 {
        if k >= last_ring {
            return f64::INFINITY;
        }
        let left = self.origin.x + (column - k) as f64 * self.side;
        let right = self.origin.x + (column + k + 1) as f64 * self.side;
        let bottom = self.origin.y + (row - k) as f64 * self.side;
        let top = self.origin.y + (row + k + 1) as f64 * self.side;
        let reach = (p.x - left).min(right - p.x).min(p.y - bottom).min(top - p.y).max(0.0);
        reach * reach
    }

    /// Where the robots of bins `first..=last` of `row` (clamped to the grid) sit in
    /// `sites`: one range, as a row's bins are adjacent there.
    fn row_range(&self, row: i64, first: i64, last: i64) -> std::ops::Range<usize> {
        let (first, last) = (first.max(0), last.min(self.columns as i64 - 1));
        if row < 0 || row >= self.rows as i64 || first > last {
            return 0..0;
        }
        let b = row as usize * self.columns;
        self.starts[b + first as usize] as usize..self.starts[b + last as usize + 1] as usize
    }

    /// Calls `f` with the place in `sites` of every robot in the ring of bins at
    /// Chebyshev distance `k` from bin `(column, row)`.
    fn for_each_in_ring(&self, column: i64, row: i64, k: i64, mut f: impl FnMut(usize)) {
        let (c, r) = (column, row);
        if k == 0 {
            self.row_range(r, c, c).for_each(f);
            return;
        }
        self.row_range(r - k, c - k, c + k).for_each(&mut f);
        self.row_range(r + k, c - k, c + k).for_each(&mut f);
        for row in (r - k + 1).max(0)..(r + k).min(self.rows as i64) {
            self.row_range(row, c - k, c - k).for_each(&mut f);
            self.row_range(row, c + k, c + k).for_each(&mut f);
        }
    }

    /// The smallest distance between two binned robots (`None` for fewer than two).
    ///
    /// Two robots less than a bin's side apart sit in the same or adjacent bins, so the
    /// pairs within a bin and with the next bins across and up are every pair that
    /// close; only when no pair is that close is every robot's nearest searched. Bins of
    /// four robots are wider than an evenly spread swarm's spacing, so that search is
    /// rare there.
    #[must_use]
    pub fn min_pair_distance(&self) -> Option<f64> {
        let (columns, rows) = (self.columns as i64, self.rows as i64);
        let row_best = |row: i64| {
            let mut best = f64::INFINITY;
            for column in 0..columns {
                let here = self.bin(column, row);
                for (i, a) in here.iter().enumerate() {
                    for b in &here[i + 1..] {
                        best = best.min((a.position - b.position).norm_squared());
                    }
                    for (dc, dr) in [(1, 0), (-1, 1), (0, 1), (1, 1)] {
                        for b in self.bin(column + dc, row + dr) {
                            best = best.min((a.position - b.position).norm_squared());
                        }
                    }
                }
            }
            best
        };
        let parallel = self.sites.len() >= PARALLEL_FROM;
        let best_squared = if parallel {
            (0..rows).into_par_iter().map(row_best).reduce(|| f64::INFINITY, f64::min)
        } else {
            (0..rows).map(row_best).fold(f64::INFINITY, f64::min)
        };
        if best_squared < self.side * self.side {
            return Some(best_squared.sqrt());
        }
        let nearest = |s: &Site| self.nearest_other_distance(s.id, s.position);
        if parallel {
            self.sites.par_iter().filter_map(nearest).reduce_with(f64::min)
        } else {
            self.sites.iter().filter_map(nearest).reduce(f64::min)
        }
    }

    /// The distance from robot `id` at `p` to the nearest other binned robot (`None`
    /// when there is none): the nearest-first search without the order.
    #[must_use]
    pub fn nearest_other_distance(&self, id: u32, p: Point) -> Option<f64> {
        let nearest = self.nearest(p);
        let (mut best, mut found) = (f64::INFINITY, false);
        for k in 0..=nearest.last_ring {
            self.for_each_in_ring(nearest.column, nearest.row, k, |i| {
                let s = &self.sites[i];
                if s.id != id {
                    best = best.min((s.position - p).norm_squared());
                    found = true;
                }
            });
            if best < self.block_reach_squared(p, nearest.column, nearest.row, k, nearest.last_ring) {
                break;
            }
        }
        found.then(|| best.sqrt())
    }
}

impl<S: BorrowMut<NearestScratch>> Nearest<'_, S> {
    /// Loads the next ring of bins, and makes ready the robots nearer than any not yet
    /// loaded, in order (equal distances by id).
    fn load_ring(&mut self) {
        let (grid, p) = (self.grid, self.p);
        // The first load is the block of rings 0..=FIRST_BLOCK at once, row by row: what
        // a cell among evenly spread robots reads.
        let k = if self.ring == 0 { FIRST_BLOCK.min(self.last_ring.max(0)) } else { self.ring };
        let NearestScratch { pending, ready } = self.scratch.borrow_mut();
        let reach = grid.block_reach_squared(p, self.column, self.row, k, self.last_ring);
        // Once every bin is loaded, every robot is ready (a squared distance can
        // overflow to infinity too).
        let ready_at = |d2: f64| d2 < reach || reach == f64::INFINITY;
        // What an earlier ring left may be ready now; the ring's robots go straight to
        // where they belong.
        let mut i = 0;
        while i < pending.len() {
            if ready_at(pending[i].0) {
                let (d2, place) = pending.swap_remove(i);
                ready.push(ready_key(d2, &grid.sites, place));
            } else {
                i += 1;
            }
        }
        let mut take = |place: usize| {
            let d2 = (grid.sites[place].position - p).norm_squared();
            if ready_at(d2) {
                ready.push(ready_key(d2, &grid.sites, place as u32));
            } else {
                pending.push((d2, place as u32));
            }
        };
        if self.ring == 0 {
            for row in self.row - k..=self.row + k {
                grid.row_range(row, self.column - k, self.column + k).for_each(&mut take);
            }
        } else {
            grid.for_each_in_ring(self.column, self.row, k, take);
        }
        self.ring = k + 1;
        ready.sort_unstable_by(|a, b| b.cmp(a));
    }
}

impl<S: BorrowMut<NearestScratch>> Iterator for Nearest<'_, S> {
    type Item = Site;

    fn next(&mut self) -> Option<Site> {
        loop {
            if let Some(key) = self.scratch.borrow_mut().ready.pop() {
                // The low 32 bits: the robot's place.
                return Some(self.grid.sites[(key as u32) as usize]);
            }
            if self.ring > self.last_ring {
                return None;
            }
            self.load_ring();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn brute_force(positions: &[(u32, Point)], p: Point) -> Vec<u32> {
        let mut all: Vec<(f64, u32)> = positions
            .iter()
            .filter(|(_, q)| q.x.is_finite() && q.y.is_finite())
            .map(|&(id, q)| ((q - p).norm_squared(), id))
            .collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        all.into_iter().map(|(_, id)| id).collect()
    }

    #[test]
    fn floor_between_is_floor_then_clamp() {
        let values = [
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            -0.0,
            0.0,
            -0.5,
            -1.0,
            -1.5,
            -1e300,
            0.999_999_999_999_999_9,
            1.0,
            2.5,
            7.0,
            7.000_000_000_000_001,
            8.0,
            1e300,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
        ];
        for t in values {
            assert_eq!(floor_between(t, -1.0, 7.0), t.floor().clamp(-1.0, 7.0) as i64, "{t}");
        }
    }

    #[test]
    fn nearest_first_is_every_robot_in_order_of_distance() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        // Uniform, clustered, and on a line (a box of zero area).
        let uniform: Vec<(u32, Point)> =
            (0..500).map(|i| (i, Point::new(rng.random::<f64>(), rng.random::<f64>()))).collect();
        let clustered: Vec<(u32, Point)> = (0..300)
            .map(|i| {
                let c = if i % 3 == 0 { 0.1 } else { 0.9 };
                (i, Point::new(c + 0.01 * rng.random::<f64>(), c + 0.01 * rng.random::<f64>()))
            })
            .collect();
        let line: Vec<(u32, Point)> = (0..50).map(|i| (i, Point::new(0.5, f64::from(i) * 0.02))).collect();
        for positions in [uniform, clustered, line] {
            let grid = SiteGrid::new(&positions);
            for _ in 0..60 {
                // Queries inside and well outside the robots' box.
                let p = Point::new(3.0 * rng.random::<f64>() - 1.0, 3.0 * rng.random::<f64>() - 1.0);
                let got: Vec<u32> = grid.nearest(p).map(|s| s.id).collect();
                let want = brute_force(&positions, p);
                assert_eq!(got, want, "query {p:?}");
                let nearest = positions.iter().find(|(id, _)| *id == want[0]).map(|(_, q)| (q - p).norm());
                assert_eq!(grid.nearest_other_distance(u32::MAX, p), nearest);
            }
        }
    }

    #[test]
    fn equal_distances_come_by_id_and_bad_positions_are_left_out() {
        let positions = [
            (5, Point::new(0.0, 1.0)),
            (2, Point::new(1.0, 0.0)),
            (9, Point::new(f64::NAN, 0.0)),
            (7, Point::new(-1.0, 0.0)),
            (3, Point::new(0.0, -1.0)),
            (4, Point::new(f64::INFINITY, 2.0)),
        ];
        let grid = SiteGrid::new(&positions);
        assert_eq!(grid.len(), 4);
        let got: Vec<u32> = grid.nearest(Point::origin()).map(|s| s.id).collect();
        assert_eq!(got, [2, 3, 5, 7]);
        assert_eq!(grid.nearest_other_distance(2, Point::new(1.0, 0.0)), Some(2.0_f64.sqrt()));
        assert_eq!(SiteGrid::new(&positions[..1]).nearest_other_distance(5, Point::new(0.0, 1.0)), None);
        assert_eq!(grid.nearest(Point::new(f64::NAN, 0.0)).count(), 0);
        assert_eq!(SiteGrid::new(&[]).nearest(Point::origin()).count(), 0);
    }

    #[test]
    fn the_smallest_pair_distance_is_the_brute_force_one() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        // Random (a pair within a bin's side), and a 3 x 3 lattice of unit spacing, whose
        // bins are 0.94 across: no pair within a bin's side.
        let random: Vec<(u32, Point)> =
            (0..300).map(|i| (i, Point::new(rng.random::<f64>(), rng.random::<f64>()))).collect();
        let sparse: Vec<(u32, Point)> = (0..9).map(|i| (i, Point::new(f64::from(i % 3), f64::from(i / 3)))).collect();
        for positions in [random, sparse] {
            let mut want = f64::INFINITY;
            for (i, (_, a)) in positions.iter().enumerate() {
                for (_, b) in &positions[i + 1..] {
                    want = want.min((a - b).norm());
                }
            }
            assert_eq!(SiteGrid::new(&positions).min_pair_distance(), Some(want));
        }
        assert_eq!(SiteGrid::new(&[(0, Point::origin())]).min_pair_distance(), None);
    }

    /// Review: robots far enough apart that a squared distance overflows were never
    /// handed on, and a box wider than a float spans overflowed the bin count.
    #[test]
    fn robots_at_extreme_distances_are_all_handed_on() {
        let far = [(0, Point::new(0.0, 0.0)), (1, Point::new(1.5e154, 0.0)), (2, Point::new(1.0, 0.0))];
        let grid = SiteGrid::new(&far);
        assert_eq!(grid.nearest(Point::origin()).map(|s| s.id).collect::<Vec<_>>(), [0, 2, 1]);
        assert_eq!(grid.nearest_other_distance(1, Point::new(1.5e154, 0.0)), Some(f64::INFINITY));
        assert_eq!(grid.min_pair_distance(), Some(1.0));
        let wide = [(0, Point::new(-1e308, -1e308)), (1, Point::new(1e308, 1e308)), (2, Point::new(0.0, 0.0))];
        let grid = SiteGrid::new(&wide);
        assert_eq!(grid.nearest(Point::new(1.0, 1.0)).map(|s| s.id).collect::<Vec<_>>(), [2, 0, 1]);
        // Beyond a float's reach the distances tie, and the ids order them.
        assert_eq!(grid.nearest(Point::new(1e308, 1e308)).map(|s| s.id).collect::<Vec<_>>(), [1, 0, 2]);
        assert_eq!(grid.within(Point::new(0.0, 0.0), 1.0).count(), 1);
        assert_eq!(grid.within(Point::new(0.0, 0.0), -1.0).count(), 0, "a negative radius holds nobody");
    }

    /// A grid binned again in its own buffers holds the new robots and nothing of the old.
    #[test]
    fn a_grid_binned_again_holds_only_the_new_robots() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(10);
        let many: Vec<(u32, Point)> =
            (0..500).map(|i| (i, Point::new(rng.random::<f64>(), rng.random::<f64>()))).collect();
        let few: Vec<(u32, Point)> = (0..40)
            .map(|i| (1000 + i, Point::new(5.0 + 0.1 * rng.random::<f64>(), -3.0 + 0.3 * rng.random::<f64>())))
            .chain([(7, Point::new(f64::NAN, 1.0))])
            .collect();
        let mut grid = SiteGrid::new(&many);
        for (positions, sites_per_bin) in [(&few, 1.0), (&Vec::new(), 1.0), (&many, 4.0), (&few, 4.0)] {
            grid.rebin(positions, sites_per_bin);
            let finite = positions.iter().filter(|(_, q)| q.x.is_finite()).count();
            assert_eq!(grid.len(), finite);
            for _ in 0..20 {
                let p = Point::new(8.0 * rng.random::<f64>() - 1.0, 6.0 * rng.random::<f64>() - 4.0);
                let got: Vec<u32> = grid.nearest(p).map(|s| s.id).collect();
                assert_eq!(got, brute_force(positions, p), "query {p:?}");
            }
            let fresh = SiteGrid::with_sites_per_bin(positions, sites_per_bin);
            assert_eq!(grid.min_pair_distance(), fresh.min_pair_distance());
            assert_eq!(grid.sites(), fresh.sites());
        }
    }

    #[test]
    fn within_is_the_robots_at_most_that_far() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        let positions: Vec<(u32, Point)> =
            (0..400).map(|i| (i, Point::new(rng.random::<f64>(), rng.random::<f64>()))).collect();
        let grid = SiteGrid::new(&positions);
        for _ in 0..50 {
            let p = Point::new(rng.random::<f64>(), rng.random::<f64>());
            let radius = 0.2 * rng.random::<f64>();
            let mut got: Vec<u32> = grid.within(p, radius).map(|s| s.id).collect();
            got.sort_unstable();
            let mut want: Vec<u32> =
                positions.iter().filter(|(_, q)| (q - p).norm() <= radius).map(|(id, _)| *id).collect();
            want.sort_unstable();
            assert_eq!(got, want);
        }
    }
}
