//! The Voronoi cell of one generator (eq. 1), exact, clipped to a convex region.

use super::clip_half_plane::clip_half_plane_in_place;
use super::{ConvexPolygon, HalfPlane, Point, Vector, clip_half_plane};

/// A generator of the tessellation: a robot's id and position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Site {
    /// Robot id, unique within the swarm; breaks ties between coincident robots.
    pub id: u32,
    /// Position, metres.
    pub position: Point,
}

/// Relative distance under which two generators count as coincident.
const COINCIDENT_RELATIVE: f64 = 1e-12;

/// The half-plane that `site` keeps against `other`.
///
/// For distinct positions it is the side of the perpendicular bisector that holds `site`.
/// Coincident robots have no bisector; the tie is broken by id with a vertical line
/// through the shared point: the lower id keeps the half `x <= p.x`, the higher id the
/// half `x >= p.x`. Two coincident robots thus split their common cell in two, and the
/// cells still tile the region (a third coincident robot gets a cell of zero area).
fn kept_half_plane(site: &Site, other: &Site, scale: f64) -> HalfPlane {
    let d = other.position - site.position;
    let apart = COINCIDENT_RELATIVE * scale;
    if d.norm_squared() > apart * apart {
        return HalfPlane::closer_to(site.position, other.position);
    }
    let sign = if site.id < other.id { 1.0 } else { -1.0 };
    let normal = Vector::new(sign, 0.0);
    HalfPlane { normal, offset: normal.dot(&site.position.coords) }
}

/// The Voronoi cell of `site` within `region`, given neighbours in order of
/// non-decreasing distance from `site`.
///
/// Stops reading neighbours at the first one farther than twice the current cell's
/// radius around the site: no farther generator can cut the cell, so the result equals the
/// cell against *all* neighbours while reading only the nearby ones (an iterator over a
/// spatial index makes a round of N cells O(N log N)). Neighbours with the site's own id
/// are skipped.
///
/// The cell is `{ q in region : |q - p| <= |q - p_j| for all j }` (closed, so shared
/// edges belong to both neighbours). It is degenerate when the site lies outside the
/// region far enough that a neighbour owns all of it, or is the middle of three
/// coincident robots.
pub fn voronoi_cell_from_nearest<I>(site: &Site, nearest: I, region: &ConvexPolygon) -> ConvexPolygon
where
    I: IntoIterator<Item = Site>,
{
    buffered_voronoi_cell(site, nearest.into_iter().map(|s| (s, 0.0)), region, 0.0)
}

/// The buffered Voronoi cell (Zhou, Wang, Bandyopadhyay and Schwager, 2017): `site`'s
/// cell with the bisector against each neighbour moved toward `site` by that neighbour's
/// margin, metres. With the robot radius as every margin, two robots that each stay in
/// their buffered cell cannot touch; a robot that adds the distance a neighbour may have
/// moved since its pose was sent keeps that guarantee against stale poses.
///
/// Neighbours come as `(site, margin)` in order of non-decreasing distance, as for
/// [`voronoi_cell_from_nearest`]; margins are clamped to `[0, max_margin]`, and no
/// neighbour farther than twice the cell's radius plus `max_margin` can cut the cell, so
/// reading stops there. A neighbour closer than twice its margin moves the line past the
/// site: the cell lies beyond it, away from that neighbour (and is degenerate when
/// nothing is left).
///
/// ```
/// use robot::geometry::{ConvexPolygon, Point, Site, buffered_voronoi_cell};
/// let unit = ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).unwrap();
/// let me = Site { id: 0, position: Point::new(0.25, 0.5) };
/// let other = Site { id: 1, position: Point::new(0.75, 0.5) };
/// // The bisector x = 0.5 moved 0.1 toward me: the strip x <= 0.4.
/// let cell = buffered_voronoi_cell(&me, [(other, 0.1)], &unit, 0.1);
/// assert!((cell.area() - 0.4).abs() < 1e-12);
/// ```
pub fn buffered_voronoi_cell<I>(site: &Site, nearest: I, region: &ConvexPolygon, max_margin: f64) -> ConvexPolygon
where
    I: IntoIterator<Item = (Site, f64)>,
{
    cut_by_neighbours(site, nearest, region.clone(), region, max_margin, &mut Vec::new())
}

/// [`buffered_voronoi_cell`] of `region` within `cell` (a part of it), with `scratch` as
/// the clipping's buffer. Coincidence is judged against the region's scale, so a robot's
/// cell and its full cell break a tie alike.
fn cut_by_neighbours<I>(
    site: &Site,
    nearest: I,
    mut cell: ConvexPolygon,
    region: &ConvexPolygon,
    max_margin: f64,
    scratch: &mut Vec<Point>,
) -> ConvexPolygon
where
    I: IntoIterator<Item = (Site, f64)>,
{
    let max_margin = if max_margin.is_finite() { max_margin.max(0.0) } else { 0.0 };
    let scale = region.diameter_bound().max((site.position.coords).norm()).max(f64::MIN_POSITIVE);
    let (mut degenerate, mut radius) = cell.degeneracy_and_reach(site.position);
    for (other, margin) in nearest {
        if other.id == site.id {
            continue;
        }
        let distance = (other.position - site.position).norm();
        if degenerate || distance > 2.0 * (radius + max_margin) {
            break;
        }
        let mut half_plane = kept_half_plane(site, &other, scale);
        let margin = if margin.is_finite() { margin.clamp(0.0, max_margin) } else { max_margin };
        half_plane.offset -= margin * half_plane.normal.norm();
        if cell.vertices().iter().all(|&v| half_plane.signed_excess(v) <= 0.0) {
            continue; // the cell is all on this robot's side: clipping would change nothing
        }
        clip_half_plane_in_place(&mut cell, &half_plane, scratch);
        (degenerate, radius) = cell.degeneracy_and_reach(site.position);
    }
    cell
}

/// Sides of the regular polygon that stands for the disk of a range-limited cell
/// (inscribed: its area is 99.4 % of the disk's, and every point of it is in range).
pub const RANGE_DISK_SIDES: u32 = 32;

/// The range-limited Voronoi cell of Cortés, Martínez and Bullo (2005): `site`'s cell
/// against the neighbours within `range` of it, intersected with the disk of radius
/// `range / 2` about it. A neighbour farther than `range` cannot cut the cell inside that
/// disk, so a robot that hears only the neighbours within its communication range
/// `range` computes it exactly, with no global knowledge. The disk is the regular
/// [`RANGE_DISK_SIDES`]-gon inscribed in it. Neighbours come in order of non-decreasing
/// distance, as for [`voronoi_cell_from_nearest`].
///
/// ```
/// use robot::geometry::{ConvexPolygon, Point, Site, range_limited_cell};
/// let unit = ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).unwrap();
/// let me = Site { id: 0, position: Point::new(0.5, 0.5) };
/// // Alone with a range of 0.4: the inscribed 32-gon of radius 0.2.
/// let cell = range_limited_cell(&me, [], &unit, 0.4);
/// let disk = std::f64::consts::PI * 0.2 * 0.2;
/// assert!(cell.area() < disk && cell.area() > 0.99 * disk);
/// ```
pub fn range_limited_cell<I>(site: &Site, nearest: I, region: &ConvexPolygon, range: f64) -> ConvexPolygon
where
    I: IntoIterator<Item = Site>,
{
    robot_cell(site, nearest.into_iter().map(|s| (s, 0.0)), region, Some(range), 0.0)
}

/// The cell a robot moves in: the one home of the rule. Its Voronoi cell among the
/// neighbours given nearest first, each bisector moved in by that neighbour's margin (a
/// buffered cell when margins are positive), and with a communication `range` only the
/// neighbours within it, the cell cut to the disk of radius `range / 2`.
pub fn robot_cell<I>(
    site: &Site,
    nearest: I,
    region: &ConvexPolygon,
    range: Option<f64>,
    max_margin: f64,
) -> ConvexPolygon
where
    I: IntoIterator<Item = (Site, f64)>,
{
    match range {
        Some(range) => {
            // The cell within the disk's bounding square first (a few vertices to clip,
            // not the disk's 32), against the neighbours that can cut it: its radius is
            // then at most range / sqrt(2), so reading stops at about the few nearest,
            // not at every robot within range. The disk cuts last, and only a cell that
            // reaches out of the circle inscribed in it (a sparse swarm's).
            let radius = 0.5 * range;
            let p = site.position;
            let corners = [
                Point::new(p.x - radius, p.y - radius),
                Point::new(p.x + radius, p.y - radius),
                Point::new(p.x + radius, p.y + radius),
                Point::new(p.x - radius, p.y + radius),
            ];
            // The cell and the clips' scratch swap buffers at every clip: both hold as many
            // vertices as a cell is likely to have, so neither grows.
            let capacity = region.vertices().len() + 8;
            let mut scratch = Vec::with_capacity(capacity);
            // A square whose corners the region holds is the region within it (the region
            // is convex): no clipping. (A range that is not positive leaves no square: the
            // clips below empty it.)
            let square = if radius > 0.0 && corners.iter().all(|&q| region.holds_strictly(q)) {
                let mut vertices = Vec::with_capacity(capacity);
                vertices.extend_from_slice(&corners);
                ConvexPolygon::from_clipped(vertices)
            } else {
                let mut square = region.clone();
                for (x, y) in [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)] {
                    let normal = Vector::new(x, y);
                    let side = HalfPlane { normal, offset: normal.dot(&p.coords) + radius };
                    clip_half_plane_in_place(&mut square, &side, &mut scratch);
                }
                square
            };
            let heard = nearest.into_iter().take_while(|(o, _)| (o.position - site.position).norm() <= range);
            let cell = cut_by_neighbours(site, heard, square, region, max_margin, &mut scratch);
            if is_full_voronoi_cell(&cell, site, range) { cell } else { within_range_disk(cell, site, range) }
        }
        None => buffered_voronoi_cell(site, nearest, region, max_margin),
    }
}

/// Whether `cell`, `site`'s unbuffered cell (every margin 0) against the neighbours
/// within `range` (before or after the range disk's cut), lies in the circle inscribed
/// in its range disk's polygon, so that the disk does not cut it and it is `site`'s full
/// Voronoi cell. (A buffered cell's far bisectors move in by their margins and may reach
/// into the disk, so this says nothing of it.)
///
/// The full cell is the heard neighbours' cell cut by the bisectors of the robots
/// farther than `range`, which lie farther than `range / 2` from `site`: they leave the
/// disk of radius `range / 2` alone, so the full cell and the heard cell agree within
/// the disk. A convex cell that reached out of the disk would cross its boundary, so a
/// heard cell strictly inside the disk is the full cell.
#[must_use]
pub fn is_full_voronoi_cell(cell: &ConvexPolygon, site: &Site, range: f64) -> bool {
    let inscribed = 0.5 * range * (std::f64::consts::PI / f64::from(RANGE_DISK_SIDES)).cos();
    let (degenerate, reach) = cell.degeneracy_and_reach(site.position);
    !degenerate && reach < inscribed
}

/// The unit vectors to the vertices of the range disk's [`RANGE_DISK_SIDES`]-gon: its
/// sides face the angles `2 pi k / n`, so its vertices lie at the angles between them.
fn range_disk_directions() -> &'static [Vector; RANGE_DISK_SIDES as usize] {
    static DIRECTIONS: std::sync::LazyLock<[Vector; RANGE_DISK_SIDES as usize]> = std::sync::LazyLock::new(|| {
        std::array::from_fn(|k| {
            let phi = 2.0 * std::f64::consts::PI * (k as f64 + 0.5) / f64::from(RANGE_DISK_SIDES);
            Vector::new(phi.cos(), phi.sin())
        })
    });
    &DIRECTIONS
}

/// `cell` intersected with the [`RANGE_DISK_SIDES`]-gon inscribed in the disk of radius
/// `range / 2` about `site`. [`robot_cell`] applies it last, to a cell that reaches out
/// of the circle the polygon inscribes.
pub fn within_range_disk(cell: ConvexPolygon, site: &Site, range: f64) -> ConvexPolygon {
    // The n-gon is clipped by the cell's edges (a cell has a handful) rather than the
    // cell by its 32 sides.
    let radius = 0.5 * range;
    let vertices = range_disk_directions().iter().map(|u| site.position + radius * u).collect();
    let mut disk = ConvexPolygon::from_clipped(vertices);
    if cell.is_degenerate() {
        return cell;
    }
    for (a, b) in cell.edges() {
        if disk.is_degenerate() {
            break;
        }
        let d = b - a;
        let normal = Vector::new(d.y, -d.x);
        disk = clip_half_plane(&disk, &HalfPlane { normal, offset: normal.dot(&a.coords) });
    }
    disk
}

/// The Voronoi cell of `site` within `region` against `neighbours` in any order.
///
/// Sorts a copy of the neighbours by distance and calls [`voronoi_cell_from_nearest`].
///
/// ```
/// use robot::geometry::{ConvexPolygon, Point, Site, voronoi_cell};
/// let unit = ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).unwrap();
/// let me = Site { id: 0, position: Point::new(0.25, 0.5) };
/// let other = Site { id: 1, position: Point::new(0.75, 0.5) };
/// // The bisector x = 0.5 halves the square: area 0.5, centroid (0.25, 0.5).
/// let cell = voronoi_cell(&me, &[other], &unit);
/// assert!((cell.area() - 0.5).abs() < 1e-15);
/// let c = cell.centroid().unwrap();
/// assert!((c.x - 0.25).abs() < 1e-15 && (c.y - 0.5).abs() < 1e-15);
/// ```
pub fn voronoi_cell(site: &Site, neighbours: &[Site], region: &ConvexPolygon) -> ConvexPolygon {
    let mut sorted: Vec<Site> = neighbours.to_vec();
    sorted.sort_by(|a, b| {
        let da = (a.position - site.position).norm_squared();
        let db = (b.position - site.position).norm_squared();
        da.total_cmp(&db).then(a.id.cmp(&b.id))
    });
    voronoi_cell_from_nearest(site, sorted, region)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Review: a range square inside the region is taken as it is, but a range that is
    /// not positive has no square (its corners came out counter-clockwise for a
    /// negative range, and a disk of the range's size was returned).
    #[test]
    fn a_range_that_is_not_positive_leaves_no_cell() {
        let unit = ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).unwrap();
        let me = Site { id: 0, position: Point::new(0.5, 0.5) };
        for range in [-0.2, -0.0, 0.0] {
            let cell = robot_cell(&me, std::iter::empty(), &unit, Some(range), 0.0);
            assert!(cell.is_degenerate(), "range {range}: {cell:?}");
        }
        // Alone with a range of 0.2: the range disk's 32-gon of radius 0.1.
        let disk = std::f64::consts::PI * 0.1 * 0.1;
        let area = robot_cell(&me, std::iter::empty(), &unit, Some(0.2), 0.0).area();
        assert!(area < disk && area > 0.99 * disk, "{area}");
    }

    fn unit() -> ConvexPolygon {
        ConvexPolygon::rectangle(0.0, 0.0, 1.0, 1.0).unwrap()
    }

    fn site(id: u32, x: f64, y: f64) -> Site {
        Site { id, position: Point::new(x, y) }
    }

    #[test]
    fn one_robot_alone_owns_the_whole_region() {
        let cell = voronoi_cell(&site(0, 0.3, 0.3), &[], &unit());
        assert_eq!(cell.area(), 1.0);
    }

    #[test]
    fn zero_robots_means_no_neighbours_to_clip_by() {
        // An empty neighbour list is the "alone" case; the region is returned as is.
        let cell = voronoi_cell_from_nearest(&site(0, 0.9, 0.1), std::iter::empty(), &unit());
        assert_eq!(cell.vertices(), unit().vertices());
    }

    #[test]
    fn two_robots_split_along_the_bisector() {
        // Robots at (0.2, 0.2) and (0.8, 0.8): the bisector x + y = 1 halves the square.
        let a = site(0, 0.2, 0.2);
        let b = site(1, 0.8, 0.8);
        let ca = voronoi_cell(&a, &[b], &unit());
        let cb = voronoi_cell(&b, &[a], &unit());
        assert!((ca.area() - 0.5).abs() < 1e-15);
        assert!((cb.area() - 0.5).abs() < 1e-15);
    }

    #[test]
    fn coincident_robots_split_their_cell_by_id() {
        let a = site(3, 0.5, 0.5);
        let b = site(7, 0.5, 0.5);
        let ca = voronoi_cell(&a, &[b], &unit());
        let cb = voronoi_cell(&b, &[a], &unit());
        // Lower id keeps x <= 0.5, higher id x >= 0.5: halves of area 0.5.
        assert!((ca.area() - 0.5).abs() < 1e-15);
        assert!((cb.area() - 0.5).abs() < 1e-15);
        assert!(ca.centroid().unwrap().x < 0.5 && cb.centroid().unwrap().x > 0.5);
    }

    #[test]
    fn three_coincident_robots_still_tile_the_region() {
        let s = [site(0, 0.4, 0.4), site(1, 0.4, 0.4), site(2, 0.4, 0.4)];
        let total: f64 = s
            .iter()
            .map(|me| {
                let others: Vec<Site> = s.iter().filter(|o| o.id != me.id).copied().collect();
                voronoi_cell(me, &others, &unit()).area()
            })
            .sum();
        assert!((total - 1.0).abs() < 1e-12, "total area {total}");
    }

    #[test]
    fn robot_on_the_boundary_has_a_proper_cell() {
        // (0, 0.5) and (1, 0.5) on opposite edges: each owns a half.
        let a = site(0, 0.0, 0.5);
        let b = site(1, 1.0, 0.5);
        let ca = voronoi_cell(&a, &[b], &unit());
        assert!((ca.area() - 0.5).abs() < 1e-15);
        assert!(ca.contains(a.position));
    }

    #[test]
    fn robot_in_a_corner_has_a_proper_cell() {
        let a = site(0, 0.0, 0.0);
        let b = site(1, 1.0, 1.0);
        let ca = voronoi_cell(&a, &[b], &unit());
        assert!((ca.area() - 0.5).abs() < 1e-15);
    }

    #[test]
    fn collinear_robots_get_strips() {
        // Robots at x = 0.1, 0.3, 0.5 on y = 0.5: the middle one owns 0.2 <= x <= 0.4.
        let s = [site(0, 0.1, 0.5), site(1, 0.3, 0.5), site(2, 0.5, 0.5)];
        let middle = voronoi_cell(&s[1], &[s[0], s[2]], &unit());
        assert!((middle.area() - 0.2).abs() < 1e-14);
        let c = middle.centroid().unwrap();
        assert!((c.x - 0.3).abs() < 1e-14 && (c.y - 0.5).abs() < 1e-14);
        let last = voronoi_cell(&s[2], &[s[0], s[1]], &unit());
        assert!((last.area() - 0.6).abs() < 1e-14);
    }

    #[test]
    fn distant_neighbours_are_not_read() {
        // Four neighbours at distance 0.02 box the site into the square 0.49..0.51
        // (radius ~0.0141). The next one, at distance ~0.57 > 2 * 0.0141, is read and
        // ends the scan; the item after it must never be pulled.
        let me = site(0, 0.5, 0.5);
        let mut items =
            vec![site(1, 0.52, 0.5), site(2, 0.48, 0.5), site(3, 0.5, 0.52), site(4, 0.5, 0.48), site(5, 0.9, 0.9)]
                .into_iter();
        let mut reads = 0;
        let counted = std::iter::from_fn(|| {
            reads += 1;
            assert!(reads <= 5, "read past the security radius");
            items.next().or(Some(site(6, 0.1, 0.1)))
        });
        let cell = voronoi_cell_from_nearest(&me, counted, &unit());
        assert!((cell.area() - 0.0004).abs() < 1e-15);
        assert_eq!(reads, 5);
    }

    #[test]
    fn cell_against_sorted_iterator_equals_cell_against_slice() {
        let me = site(0, 0.3, 0.6);
        let others = [site(1, 0.9, 0.1), site(2, 0.35, 0.65), site(3, 0.1, 0.1), site(4, 0.6, 0.6)];
        let a = voronoi_cell(&me, &others, &unit());
        let mut brute = unit();
        for o in &others {
            brute = clip_half_plane(&brute, &HalfPlane::closer_to(me.position, o.position));
        }
        assert!((a.area() - brute.area()).abs() < 1e-15);
    }

    /// A range-limited cell the range disk does not reach is the full Voronoi cell (what
    /// lets the lockstep engine's H reuse a robot's own cell); one it reaches is not.
    #[test]
    fn a_range_limited_cell_inside_its_disk_is_the_full_voronoi_cell() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let sites: Vec<Site> =
            (0..400).map(|id| site(id, rng.random_range(0.0..1.0), rng.random_range(0.0..1.0))).collect();
        let (range, mut full_cells, mut cut_cells) = (0.2, 0, 0);
        for me in &sites {
            let mut nearest: Vec<Site> = sites.clone();
            nearest.sort_by(|a, b| (a.position - me.position).norm().total_cmp(&(b.position - me.position).norm()));
            let limited = range_limited_cell(me, nearest.iter().copied(), &unit(), range);
            let full = voronoi_cell_from_nearest(me, nearest.iter().copied(), &unit());
            if is_full_voronoi_cell(&limited, me, range) {
                full_cells += 1;
                assert!((limited.area() - full.area()).abs() <= 1e-15, "{limited:?} vs {full:?}");
                let centroid = |c: &ConvexPolygon| {
                    crate::density::Density::cell_moments(&crate::density::Uniform, c).centroid().unwrap()
                };
                assert!((centroid(&limited) - centroid(&full)).norm() <= 1e-15);
            } else {
                cut_cells += 1;
                assert!(full.area() > limited.area(), "a cut cell is smaller than the full one");
            }
        }
        // Robots 0.05 m apart on average, a 0.1 m disk: most cells are full, some are not.
        assert!(full_cells > 300 && cut_cells > 0, "{full_cells} full, {cut_cells} cut");
        // A robot alone: its cell is the disk's polygon, cut.
        let alone = range_limited_cell(&sites[0], [], &unit(), range);
        assert!(!is_full_voronoi_cell(&alone, &sites[0], range));
    }
}
