//! A bounding-volume hierarchy over the scene's triangles, for the core's own G-buffer pass:
//! binned surface-area-heuristic build [Wald2007], slab tests against the nodes' boxes and
//! Möller–Trumbore against the triangles [Möller1997]. Closest hits for camera rays, any hit for
//! shadow rays. Single precision, as Cycles traces.

/// A triangle as the intersection test wants it: a vertex and two edges.
#[derive(Debug, Clone, Copy)]
struct Tri {
    v0: [f32; 3],
    e1: [f32; 3],
    e2: [f32; 3],
    /// Its index in the caller's triangle list.
    id: u32,
}

#[derive(Debug, Clone, Copy)]
struct Node {
    lo: [f32; 3],
    hi: [f32; 3],
    /// Leaf: its first triangle; interior: its left child (the right one follows the left's subtree).
    first: u32,
    /// Leaf: how many triangles; interior: 0, and `right` holds the right child.
    count: u32,
    right: u32,
    /// Interior: the axis it is split along (the left child holds the lower centres).
    axis: u32,
}

/// The closest hit of a ray: distance, the caller's triangle index, barycentrics of v1 and v2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    pub t: f32,
    pub triangle: u32,
    pub u: f32,
    pub v: f32,
}

pub struct Bvh {
    nodes: Vec<Node>,
    tris: Vec<Tri>,
}

const BINS: usize = 12;
const LEAF: usize = 4;
const MAX_DEPTH: usize = 60;

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[derive(Clone, Copy)]
struct Bounds {
    lo: [f32; 3],
    hi: [f32; 3],
}

impl Bounds {
    const EMPTY: Bounds = Bounds { lo: [f32::INFINITY; 3], hi: [f32::NEG_INFINITY; 3] };
    fn grow(&mut self, p: [f32; 3]) {
        for c in 0..3 {
            self.lo[c] = self.lo[c].min(p[c]);
            self.hi[c] = self.hi[c].max(p[c]);
        }
    }
    /// The union (an empty box joins as nothing).
    fn join(&mut self, b: &Bounds) {
        for c in 0..3 {
            self.lo[c] = self.lo[c].min(b.lo[c]);
            self.hi[c] = self.hi[c].max(b.hi[c]);
        }
    }
    fn area(&self) -> f32 {
        let d = sub(self.hi, self.lo);
        if d[0] < 0.0 {
            return 0.0;
        }
        2.0 * (d[0] * d[1] + d[1] * d[2] + d[2] * d[0])
    }
}

impl Bvh {
    /// Builds the hierarchy over `vertices` (three per triangle). Degenerate triangles are kept
    /// (they are never hit).
    pub fn new(vertices: &[[f32; 3]]) -> Bvh {
        let n = vertices.len() / 3;
        let mut boxes = Vec::with_capacity(n);
        let mut centres = Vec::with_capacity(n);
        for t in 0..n {
            let mut b = Bounds::EMPTY;
            for k in 0..3 {
                b.grow(vertices[3 * t + k]);
            }
            centres.push([(b.lo[0] + b.hi[0]) * 0.5, (b.lo[1] + b.hi[1]) * 0.5, (b.lo[2] + b.hi[2]) * 0.5]);
            boxes.push(b);
        }
        let mut order: Vec<u32> = (0..n as u32).collect();
        let mut nodes = Vec::with_capacity(2 * n.max(1));
        nodes.push(Node { lo: [0.0; 3], hi: [0.0; 3], first: 0, count: 0, right: 0, axis: 0 });
        // (node, start, end) still to split
        let mut todo = vec![(0usize, 0usize, n, 0usize)];
        while let Some((node, start, end, depth)) = todo.pop() {
            let mut b = Bounds::EMPTY;
            let mut cb = Bounds::EMPTY;
            for &t in &order[start..end] {
                b.join(&boxes[t as usize]);
                cb.grow(centres[t as usize]);
            }
            nodes[node].lo = b.lo;
            nodes[node].hi = b.hi;
            let count = end - start;
            // Depth is bounded so that a walk's stack (one entry per level, plus one) never fills.
            let split = if count <= LEAF || depth >= MAX_DEPTH {
                None
            } else {
                best_split(&order[start..end], &boxes, &centres, &cb, b.area(), count)
            };
            let Some((axis, at)) = split else {
                nodes[node].first = start as u32;
                nodes[node].count = count as u32;
                continue;
            };
            // Partition by the bin the centre falls in.
            let (lo, ext) = (cb.lo[axis], cb.hi[axis] - cb.lo[axis]);
            let bin = |t: u32| (((centres[t as usize][axis] - lo) / ext * BINS as f32) as usize).min(BINS - 1);
            let slice = &mut order[start..end];
            let mut i = 0;
            for j in 0..slice.len() {
                if bin(slice[j]) < at {
                    slice.swap(i, j);
                    i += 1;
                }
            }
            let mid = start + i;
            let left = nodes.len();
            nodes.push(Node { lo: [0.0; 3], hi: [0.0; 3], first: 0, count: 0, right: 0, axis: 0 });
            let right = nodes.len();
            nodes.push(Node { lo: [0.0; 3], hi: [0.0; 3], first: 0, count: 0, right: 0, axis: 0 });
            nodes[node].first = left as u32;
            nodes[node].right = right as u32;
            nodes[node].axis = axis as u32;
            todo.push((left, start, mid, depth + 1));
            todo.push((right, mid, end, depth + 1));
        }
        let tris = order
            .iter()
            .map(|&t| {
                let (a, b, c) = (vertices[3 * t as usize], vertices[3 * t as usize + 1], vertices[3 * t as usize + 2]);
                Tri { v0: a, e1: sub(b, a), e2: sub(c, a), id: t }
            })
            .collect();
        Bvh { nodes, tris }
    }

    /// The nearest hit along `o + t d` for t in (tmin, tmax).
    pub fn closest(&self, o: [f32; 3], d: [f32; 3], tmin: f32, tmax: f32) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        let mut far = tmax;
        self.walk(o, d, tmin, &mut far, |tri, t, u, v| {
            best = Some(Hit { t, triangle: tri.id, u, v });
            false
        });
        best
    }

    /// Whether anything lies along `o + t d` for t in (tmin, tmax).
    pub fn occluded(&self, o: [f32; 3], d: [f32; 3], tmin: f32, tmax: f32) -> bool {
        let mut hit = false;
        let mut far = tmax;
        self.walk(o, d, tmin, &mut far, |_, _, _, _| {
            hit = true;
            true
        });
        hit
    }

    /// Visits the triangles hit in (tmin, far), shrinking `far` to each hit; `on_hit` returns
    /// true to stop.
    fn walk(&self, o: [f32; 3], d: [f32; 3], tmin: f32, far: &mut f32, mut on_hit: impl FnMut(&Tri, f32, f32, f32) -> bool) {
        if self.tris.is_empty() {
            return;
        }
        let inv = [1.0 / d[0], 1.0 / d[1], 1.0 / d[2]];
        let mut stack = [0u32; 64];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let node = &self.nodes[stack[top] as usize];
            if !slab(node, o, inv, tmin, *far) {
                continue;
            }
            if node.count > 0 {
                for tri in &self.tris[node.first as usize..(node.first + node.count) as usize] {
                    if let Some((t, u, v)) = intersect(tri, o, d, tmin, *far) {
                        *far = t;
                        if on_hit(tri, t, u, v) {
                            return;
                        }
                    }
                }
            } else {
                // The nearer child last, so that it is visited first.
                let (l, r) = (node.first, node.right);
                let near_left = d[node.axis as usize] >= 0.0;
                let (a, b) = if near_left { (r, l) } else { (l, r) };
                stack[top] = a;
                stack[top + 1] = b;
                top += 2;
            }
        }
    }
}

/// The SAH's best (axis, bin boundary) over `BINS` bins of the centres, or None when no split
/// beats a leaf.
fn best_split(order: &[u32], boxes: &[Bounds], centres: &[[f32; 3]], cb: &Bounds, area: f32, count: usize) -> Option<(usize, usize)> {
    let mut best = (f32::INFINITY, 0, 0);
    for axis in 0..3 {
        let ext = cb.hi[axis] - cb.lo[axis];
        if !(ext > 0.0) {
            continue;
        }
        let mut bins = [(Bounds::EMPTY, 0usize); BINS];
        for &t in order {
            let k = (((centres[t as usize][axis] - cb.lo[axis]) / ext * BINS as f32) as usize).min(BINS - 1);
            bins[k].0.join(&boxes[t as usize]);
            bins[k].1 += 1;
        }
        // Sweep from the right for the right side's areas, then from the left.
        let mut right_area = [0.0f32; BINS];
        let mut right_count = [0usize; BINS];
        let (mut b, mut c) = (Bounds::EMPTY, 0);
        for k in (1..BINS).rev() {
            b.join(&bins[k].0);
            c += bins[k].1;
            right_area[k] = b.area();
            right_count[k] = c;
        }
        let (mut b, mut c) = (Bounds::EMPTY, 0);
        for k in 1..BINS {
            b.join(&bins[k - 1].0);
            c += bins[k - 1].1;
            if c == 0 || right_count[k] == 0 {
                continue;
            }
            let cost = b.area() * c as f32 + right_area[k] * right_count[k] as f32;
            if cost < best.0 {
                best = (cost, axis, k);
            }
        }
    }
    // A leaf costs `count` tests over the whole area; a split one traversal more.
    (best.0 < area * (count as f32 - 1.0)).then_some((best.1, best.2))
}

fn slab(n: &Node, o: [f32; 3], inv: [f32; 3], tmin: f32, tmax: f32) -> bool {
    // Written out per axis: comparisons, so that a NaN (0·∞ on a box face) leaves the bounds
    // as they were.
    let (mut t0, mut t1) = (tmin, tmax);
    let mut axis = |lo: f32, hi: f32, o: f32, inv: f32| {
        let (a, b) = ((lo - o) * inv, (hi - o) * inv);
        let (near, far) = if a < b { (a, b) } else { (b, a) };
        if near > t0 {
            t0 = near;
        }
        if far < t1 {
            t1 = far;
        }
    };
    axis(n.lo[0], n.hi[0], o[0], inv[0]);
    axis(n.lo[1], n.hi[1], o[1], inv[1]);
    axis(n.lo[2], n.hi[2], o[2], inv[2]);
    t0 <= t1
}

/// Möller–Trumbore: (t, u, v) of the hit in (tmin, tmax), two-sided.
fn intersect(tri: &Tri, o: [f32; 3], d: [f32; 3], tmin: f32, tmax: f32) -> Option<(f32, f32, f32)> {
    let p = cross(d, tri.e2);
    let det = dot(tri.e1, p);
    if det.abs() < 1e-20 {
        return None;
    }
    let inv = 1.0 / det;
    let s = sub(o, tri.v0);
    let u = dot(s, p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = cross(s, tri.e1);
    let v = dot(d, q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = dot(tri.e2, q) * inv;
    (t > tmin && t < tmax).then_some((t, u, v))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::random::SplitMix64;

    fn brute(v: &[[f32; 3]], o: [f32; 3], d: [f32; 3]) -> Option<(f32, u32)> {
        let mut best: Option<(f32, u32)> = None;
        for t in 0..v.len() / 3 {
            let tri = Tri { v0: v[3 * t], e1: sub(v[3 * t + 1], v[3 * t]), e2: sub(v[3 * t + 2], v[3 * t]), id: t as u32 };
            if let Some((h, _, _)) = intersect(&tri, o, d, 0.0, best.map_or(f32::INFINITY, |b| b.0)) {
                best = Some((h, t as u32));
            }
        }
        best
    }

    #[test]
    fn the_hierarchy_finds_what_testing_every_triangle_finds() {
        let mut r = SplitMix64(7);
        let mut v = Vec::new();
        for _ in 0..2000 {
            let c = [r.range(-5.0, 5.0) as f32, r.range(-5.0, 5.0) as f32, r.range(-5.0, 5.0) as f32];
            for _ in 0..3 {
                v.push([c[0] + r.range(-0.4, 0.4) as f32, c[1] + r.range(-0.4, 0.4) as f32, c[2] + r.range(-0.4, 0.4) as f32]);
            }
        }
        let bvh = Bvh::new(&v);
        let (mut hits, mut misses) = (0, 0);
        for _ in 0..3000 {
            let o = [r.range(-8.0, 8.0) as f32, r.range(-8.0, 8.0) as f32, r.range(-8.0, 8.0) as f32];
            let d = [r.normal() as f32, r.normal() as f32, r.normal() as f32];
            let want = brute(&v, o, d);
            let got = bvh.closest(o, d, 0.0, f32::INFINITY);
            assert_eq!(got.map(|h| (h.t, h.triangle)), want);
            assert_eq!(bvh.occluded(o, d, 0.0, f32::INFINITY), want.is_some());
            if let Some((t, _)) = want {
                // Nothing is hit before the closest hit.
                assert!(!bvh.occluded(o, d, 0.0, t * 0.999));
                hits += 1;
            } else {
                misses += 1;
            }
        }
        assert!(hits > 300 && misses > 300, "{hits} hits, {misses} misses");
    }

    #[test]
    fn a_grid_of_small_triangles_under_a_large_one_ends_in_small_leaves() {
        // A 40 × 40 grid of quads beside one large triangle (the shape of a floor under a car):
        // empty bins must not stop the splits.
        let mut v = vec![[-60.0, -60.0, 0.0], [60.0, -60.0, 0.0], [0.0, 60.0, 0.0]];
        for i in 0..40 {
            for j in 0..40 {
                let (x, y) = (i as f32 * 0.05, j as f32 * 0.05);
                v.extend_from_slice(&[[x, y, 1.0], [x + 0.05, y, 1.0], [x, y + 0.05, 1.0]]);
            }
        }
        let bvh = Bvh::new(&v);
        let biggest = bvh.nodes.iter().filter(|n| n.count > 0).map(|n| n.count).max().unwrap();
        assert!(biggest <= 2 * LEAF as u32, "a leaf of {biggest} triangles");
    }

    #[test]
    fn barycentrics_put_the_hit_on_the_triangle() {
        let v = [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 4.0, 0.0]];
        let bvh = Bvh::new(&v);
        let h = bvh.closest([0.5, 1.0, 3.0], [0.0, 0.0, -1.0], 0.0, 10.0).unwrap();
        assert_eq!((h.t, h.u, h.v), (3.0, 0.25, 0.25));
        assert!(bvh.closest([0.5, 1.0, 3.0], [0.0, 0.0, -1.0], 0.0, 2.9).is_none());
        assert!(bvh.closest([3.0, 3.0, 3.0], [0.0, 0.0, -1.0], 0.0, 10.0).is_none());
    }
}
