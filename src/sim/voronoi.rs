//! Voronoi cells clipped to the arena, computed by cutting the arena square with one bisector
//! half-plane per other site. Fixed capacity: no heap allocation.

use super::vec2::Vec2;

/// Vertex capacity: 4 arena corners plus one new vertex per cut (at most 8 pursuers + 1 evader).
const CAPACITY: usize = 16;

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
        let h = half_width;
        self.vertices[0] = Vec2::new(-h, -h);
        self.vertices[1] = Vec2::new(h, -h);
        self.vertices[2] = Vec2::new(h, h);
        self.vertices[3] = Vec2::new(-h, h);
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
            *s = normal.dot(*v) - offset;
            any_outside |= *s > 0.0;
        }
        // Most cuts by a far site miss the polygon entirely: nothing to do.
        if !any_outside {
            return false;
        }
        let mut m = 0;
        for i in 0..n {
            let j = if i + 1 == n { 0 } else { i + 1 };
            let (a, b) = (self.vertices[i], self.vertices[j]);
            let (sa, sb) = (side[i], side[j]);
            let edge_tag = self.tags[i];
            if sa <= 0.0 {
                // `a` is kept; the edge leaving it keeps its tag whether or not it is cut short.
                out.vertices[m] = a;
                out.tags[m] = edge_tag;
                m += 1;
                if sb > 0.0 {
                    // Leaving the half-plane: the cut edge starts at the crossing.
                    out.vertices[m] = a + (b - a) * (sa / (sa - sb));
                    out.tags[m] = tag;
                    m += 1;
                }
            } else if sb <= 0.0 {
                // Entering the half-plane: the crossing continues the original edge towards `b`.
                out.vertices[m] = a + (b - a) * (sa / (sa - sb));
                out.tags[m] = edge_tag;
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
        let mut c = Vec2::ZERO;
        let mut a = 0.0;
        for (i, &p) in v.iter().enumerate() {
            let q = next_vertex(v, i);
            let w = p.cross(q);
            a += w;
            c += (p + q) * w;
        }
        if a.abs() < 1e-12 {
            let mut mean = Vec2::ZERO;
            for p in v {
                mean += *p;
            }
            return mean / v.len().max(1) as f64;
        }
        c / (3.0 * a)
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
            if t < 64 && (v[next] - v[i]).norm_sq() > 1e-18 {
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
        // Points no farther from `me` than from `other`: 2 x.(other - me) <= |other|^2 - |me|^2.
        let normal = other - me;
        let offset = 0.5 * (other.norm_sq() - me.norm_sq());
        if front.clip_into(normal, offset, j as u8, back) {
            std::mem::swap(&mut front, &mut back);
        }
    }
    f(front)
}
