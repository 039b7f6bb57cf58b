//! Voronoi cells clipped to the arena, computed by cutting the arena square with one bisector
//! half-plane per other site. Fixed capacity: no heap allocation.
//!
//! What a cell is made of (its capacity, the arena square, each cut's bisector, the cut of an
//! edge and its crossing's tag, the centroid's sums and its fallback to the vertex mean) is
//! written once here, over [`Real`], for this clipper and for the batched core's (`sim::block`).

use super::num::{Cond, Real};
use super::vec2::{Vec2, V2};

/// Vertex capacity: 4 arena corners plus one new vertex per cut (at most 8 pursuers + 1 evader).
pub(crate) const CAPACITY: usize = 16;

/// Tag of an edge that lies on the arena wall rather than on a bisector.
pub const WALL: u8 = u8::MAX;

/// A convex polygon, counter-clockwise, whose edge `i` (from vertex `i` to `i + 1`) carries a tag:
/// the index of the site whose bisector it lies on, or [`WALL`].
#[derive(Debug, Clone, Copy)]
pub struct ConvexPolygon {
    vertices: [Vec2; CAPACITY],
    tags: [u8; CAPACITY],
    len: usize,
}

impl ConvexPolygon {
    /// The square `[-half_width, half_width]^2`.
    pub fn square(half_width: f64) -> Self {
        let mut p = ConvexPolygon::blank();
        p.make_square(half_width);
        p
    }

    /// Turns `self` into [`ConvexPolygon::square`] in place.
    fn make_square(&mut self, half_width: f64) {
        self.vertices[..4].copy_from_slice(&arena_corners(half_width));
        self.tags[..4].fill(WALL);
        self.len = 4;
    }

    pub fn vertices(&self) -> &[Vec2] {
        &self.vertices[..self.len]
    }

    pub fn is_empty(&self) -> bool {
        self.len < 3
    }

    /// A polygon with no vertices, to be written by [`ConvexPolygon::clip_into`].
    fn blank() -> Self {
        ConvexPolygon {
            vertices: [Vec2::ZERO; CAPACITY],
            tags: [WALL; CAPACITY],
            len: 0,
        }
    }

    /// Keeps the part where `normal . x <= offset`; the new edge along the cut is tagged `tag`.
    pub fn clip(&mut self, normal: Vec2, offset: f64, tag: u8) {
        let before = *self;
        before.clip_into(normal, offset, tag, self);
    }

    /// Writes into `out` the part of `self` where `normal . x <= offset`, the new edge along the
    /// cut tagged `tag`, and returns true; returns false, leaving `out` alone, when the half-plane
    /// holds all of `self` (then the cut polygon is `self` itself).
    fn clip_into(&self, normal: Vec2, offset: f64, tag: u8, out: &mut ConvexPolygon) -> bool {
        let n = self.len;
        let mut side = [0.0f64; CAPACITY];
        let mut any_outside = false;
        for (s, v) in side.iter_mut().zip(&self.vertices[..n]) {
            *s = side_of(normal, offset, *v);
            any_outside |= !inside(*s);
        }
        // Most cuts by a far site miss the polygon entirely: nothing to do.
        if !any_outside {
            return false;
        }
        // The output order is this polygon's own: each kept vertex, then its edge's crossing.
        // The same cut as [`cut_edge`], branching where the lanes select: this runs for every
        // pursuer's cell on every step of a lone game.
        let mut m = 0;
        for i in 0..n {
            let j = if i + 1 == n { 0 } else { i + 1 };
            let (a, b) = (self.vertices[i], self.vertices[j]);
            let (sa, sb) = (side[i], side[j]);
            let edge_tag = self.tags[i];
            if inside(sa) {
                out.vertices[m] = a;
                out.tags[m] = edge_tag;
                m += 1;
                if !inside(sb) {
                    out.vertices[m] = crossing_point(a, b, sa, sb);
                    out.tags[m] = tag_of_crossing(true, tag, edge_tag);
                    m += 1;
                }
            } else if inside(sb) {
                out.vertices[m] = crossing_point(a, b, sa, sb);
                out.tags[m] = tag_of_crossing(false, tag, edge_tag);
                m += 1;
            }
        }
        out.len = m;
        true
    }

    /// Signed area (positive for counter-clockwise), shoelace formula.
    pub fn area(&self) -> f64 {
        let v = self.vertices();
        let mut a = 0.0;
        for (i, p) in v.iter().enumerate() {
            a += p.cross(next_vertex(v, i));
        }
        a * 0.5
    }

    /// Area centroid; the vertex mean for a degenerate polygon.
    pub fn centroid(&self) -> Vec2 {
        let v = self.vertices();
        let mut moment = Vec2::ZERO;
        let mut twice_area = 0.0;
        for (i, &p) in v.iter().enumerate() {
            let (w, m) = centroid_terms(p, next_vertex(v, i));
            twice_area += w;
            moment += m;
        }
        // centroid_of's choice, branching where the lanes select: the lone game sums the
        // vertices and divides only for the side it takes.
        if is_degenerate(twice_area) {
            vertex_mean(v.iter().fold(Vec2::ZERO, |sum, &p| sum + p), v.len() as f64)
        } else {
            area_centroid(twice_area, moment)
        }
    }

    /// Whether an edge of positive length lies on site `tag`'s bisector.
    pub fn has_edge_tagged(&self, tag: u8) -> bool {
        tag < 64 && self.bisector_mask() & (1u64 << tag) != 0
    }

    /// Bit `j` is set when an edge of positive length lies on site `j`'s bisector (j < 64): the
    /// sites whose cells border this one.
    pub fn bisector_mask(&self) -> u64 {
        let v = self.vertices();
        let mut mask = 0u64;
        for i in 0..v.len() {
            let t = self.tags[i];
            let next = if i + 1 == v.len() { 0 } else { i + 1 };
            if t < 64 && has_length(v[i], v[next]) {
                mask |= 1u64 << t;
            }
        }
        mask
    }

    /// Whether `p` lies inside or on the polygon.
    pub fn contains(&self, p: Vec2, tolerance: f64) -> bool {
        let v = self.vertices();
        (0..v.len()).all(|i| {
            let (a, b) = (v[i], v[(i + 1) % v.len()]);
            let edge = b - a;
            edge.cross(p - a) >= -tolerance * edge.norm()
        })
    }
}

/// The vertex after `v[i]`, going round (a comparison instead of a remainder's division).
#[inline]
fn next_vertex(v: &[Vec2], i: usize) -> Vec2 {
    if i + 1 == v.len() {
        v[0]
    } else {
        v[i + 1]
    }
}

/// The Voronoi cell of `sites[index]` among `sites`, clipped to the arena. Edges on the bisector with
/// site `j` carry tag `j`.
pub fn voronoi_cell(sites: &[Vec2], index: usize, half_width: f64) -> ConvexPolygon {
    with_voronoi_cell(sites, index, half_width, |cell| *cell)
}

/// Hands [`voronoi_cell`]'s polygon to `f` where it was built, without copying it out. The cuts
/// alternate between two buffers, so no cut copies the polygon either.
pub fn with_voronoi_cell<R>(
    sites: &[Vec2],
    index: usize,
    half_width: f64,
    f: impl FnOnce(&ConvexPolygon) -> R,
) -> R {
    let mut a = ConvexPolygon::blank();
    a.make_square(half_width);
    let mut b = ConvexPolygon::blank();
    let (mut front, mut back) = (&mut a, &mut b);
    let me = sites[index];
    for (j, &other) in sites.iter().enumerate() {
        if j == index || other == me {
            continue;
        }
        let (normal, offset) = bisector(me, other);
        if front.clip_into(normal, offset, j as u8, back) {
            std::mem::swap(&mut front, &mut back);
        }
    }
    f(front)
}

/// The arena square `[-half_width, half_width]^2`, counter-clockwise from `(-h, -h)`: every cell
/// before its first cut, each edge on a [`WALL`].
#[inline(always)]
pub(crate) fn arena_corners(half_width: f64) -> [Vec2; 4] {
    let h = half_width;
    [
        Vec2::new(-h, -h),
        Vec2::new(h, -h),
        Vec2::new(h, h),
        Vec2::new(-h, h),
    ]
}

/// The half-plane of points no farther from `me` than from `other`, as `(normal, offset)` of
/// `normal . x <= offset`: 2 x.(other - me) <= |other|^2 - |me|^2. A site on top of `me` gives
/// the whole plane (`0 <= 0`).
#[inline(always)]
pub(crate) fn bisector<N: Real>(me: V2<N>, other: V2<N>) -> (V2<N>, N) {
    let normal = other - me;
    let offset = N::splat(0.5) * (other.norm_sq() - me.norm_sq());
    (normal, offset)
}

/// How far `v` lies outside the half-plane `normal . x <= offset` (scaled by |normal|).
#[inline(always)]
pub(crate) fn side_of<N: Real>(normal: V2<N>, offset: N, v: V2<N>) -> N {
    normal.dot(v) - offset
}

/// Whether a vertex at `side` ([`side_of`]) is kept by the cut.
#[inline(always)]
pub(crate) fn inside<N: Real>(side: N) -> N::Mask {
    side.le(N::splat(0.0))
}

/// What a cut does to the edge from `a` to `b`.
pub(crate) struct EdgeCut<N: Real> {
    /// `a` is kept.
    pub keeps: N::Mask,
    /// The edge crosses the cut line: its crossing becomes a vertex.
    pub crosses: N::Mask,
    /// The crossing, where the edge crosses (elsewhere any value).
    pub crossing: V2<N>,
}

/// The cut of the edge from `a` to `b`, whose ends lie at `sa` and `sb` ([`side_of`]).
#[inline(always)]
pub(crate) fn cut_edge<N: Real>(a: V2<N>, b: V2<N>, sa: N, sb: N) -> EdgeCut<N> {
    let (a_in, b_in) = (inside(sa), inside(sb));
    let crosses = (a_in & !b_in) | (!a_in & b_in);
    let crossing = if crosses.any() {
        crossing_point(a, b, sa, sb)
    } else {
        a
    };
    EdgeCut {
        keeps: a_in,
        crosses,
        crossing,
    }
}

/// [`crossing_tag`] for one polygon's small-integer tags (exact as f64, the batched clipper's
/// lane type).
#[inline(always)]
fn tag_of_crossing(keeps: bool, cut_tag: u8, edge_tag: u8) -> u8 {
    crossing_tag(keeps, f64::from(cut_tag), f64::from(edge_tag)) as u8
}

/// Where the edge from `a` to `b` crosses the cut line, its ends lying at `sa` and `sb`
/// ([`side_of`]) on either side of it.
#[inline(always)]
pub(crate) fn crossing_point<N: Real>(a: V2<N>, b: V2<N>, sa: N, sb: N) -> V2<N> {
    a + (b - a) * (sa / (sa - sb))
}

/// The tag of the vertex a cut adds where it crosses an edge tagged `edge_tag`, the edge's start
/// being kept where `keeps`: leaving the half-plane, the cut's own edge (tagged `cut_tag`) starts
/// there; entering it, the crossing continues the original edge.
#[inline(always)]
pub(crate) fn crossing_tag<N: Real>(keeps: N::Mask, cut_tag: N, edge_tag: N) -> N {
    N::select(keeps, cut_tag, edge_tag)
}

/// The edge `p -> q`'s share of the shoelace sums: `p x q` of twice the area, `(p + q)(p x q)`
/// of six times the area times the centroid.
#[inline(always)]
pub(crate) fn centroid_terms<N: Real>(p: V2<N>, q: V2<N>) -> (N, V2<N>) {
    let w = p.cross(q);
    (w, (p + q) * w)
}

/// A polygon's centroid from its sums over its `count` vertices: [`centroid_terms`]' `twice_area`
/// and `moment`, and the vertices' own `sum`. The area centroid, or the vertex mean for a
/// polygon too thin for it.
#[inline(always)]
pub(crate) fn centroid_of<N: Real>(twice_area: N, moment: V2<N>, sum: V2<N>, count: N) -> V2<N> {
    V2::select(
        is_degenerate(twice_area),
        vertex_mean(sum, count),
        area_centroid(twice_area, moment),
    )
}

/// Whether a polygon with twice the area `twice_area` is too thin for its area centroid (under
/// 1e-12 in magnitude).
#[inline(always)]
pub(crate) fn is_degenerate<N: Real>(twice_area: N) -> N::Mask {
    twice_area.abs().lt(N::splat(1e-12))
}

/// The area centroid from [`centroid_terms`]' sums.
#[inline(always)]
fn area_centroid<N: Real>(twice_area: N, moment: V2<N>) -> V2<N> {
    moment / (N::splat(3.0) * twice_area)
}

/// The mean of `count` vertices summing to `sum` (the origin for none).
#[inline(always)]
fn vertex_mean<N: Real>(sum: V2<N>, count: N) -> V2<N> {
    sum / count.max(N::splat(1.0))
}

/// Whether the edge `p -> q` has positive length (a vertex pair from a cut through a corner is
/// not a shared border).
#[inline(always)]
pub(crate) fn has_length<N: Real>(p: V2<N>, q: V2<N>) -> N::Mask {
    (q - p).norm_sq().gt(N::splat(1e-18))
}
