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

/// A node of the 4-wide hierarchy the walk uses: its children's boxes side by side, so one SIMD
/// slab test tries all four [Wald2008].
#[derive(Debug, Clone, Copy)]
struct Wide {
    lo: [f32x4; 3],
    hi: [f32x4; 3],
    /// Per child: a wide node's index (`count` 0), or a leaf's first triangle and count.
    child: [u32; 4],
    count: [u32; 4],
    /// The slots in use, as bits.
    used: i32,
}

pub struct Bvh {
    wide: Vec<Wide>,
    tris: Vec<Tri>,
}

use wide::{f32x4, CmpLe};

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
    /// Builds the hierarchy over `vertices` (three per triangle): a binary SAH tree, collapsed
    /// into 4-wide nodes. Degenerate triangles are kept (they are never hit).
    pub fn new(vertices: &[[f32; 3]]) -> Bvh {
        let (nodes, order) = binary(vertices);
        let tris = order
            .iter()
            .map(|&t| {
                let (a, b, c) = (vertices[3 * t as usize], vertices[3 * t as usize + 1], vertices[3 * t as usize + 2]);
                Tri { v0: a, e1: sub(b, a), e2: sub(c, a), id: t }
            })
            .collect();
        Bvh { wide: collapse(&nodes), tris }
    }
}

/// The binary SAH tree (nodes, the root first) and the triangles' order its leaves index.
fn binary(vertices: &[[f32; 3]]) -> (Vec<Node>, Vec<u32>) {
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
        let split =
            if count <= LEAF || depth >= MAX_DEPTH { None } else { best_split(&order[start..end], &boxes, &centres, &cb, b.area(), count) };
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
    (nodes, order)
}

impl Bvh {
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
        let o4 = [f32x4::splat(o[0]), f32x4::splat(o[1]), f32x4::splat(o[2])];
        let inv4 = [f32x4::splat(1.0 / d[0]), f32x4::splat(1.0 / d[1]), f32x4::splat(1.0 / d[2])];
        let mut stack = [0u32; 3 * MAX_DEPTH + 4];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let node = &self.wide[stack[top] as usize];
            let (mut t0, mut t1) = (f32x4::splat(tmin), f32x4::splat(*far));
            for c in 0..3 {
                let a = (node.lo[c] - o4[c]) * inv4[c];
                let b = (node.hi[c] - o4[c]) * inv4[c];
                // NaN-aware: a NaN (0·∞ on a box face) leaves the bounds as they were.
                t0 = t0.max(a.min(b));
                t1 = t1.min(a.max(b));
            }
            let mut hits = t0.cmp_le(t1).move_mask() & node.used;
            while hits != 0 {
                let k = hits.trailing_zeros() as usize;
                hits &= hits - 1;
                if node.count[k] > 0 {
                    let first = node.child[k] as usize;
                    for tri in &self.tris[first..first + node.count[k] as usize] {
                        if let Some((t, u, v)) = intersect(tri, o, d, tmin, *far) {
                            *far = t;
                            if on_hit(tri, t, u, v) {
                                return;
                            }
                        }
                    }
                } else {
                    stack[top] = node.child[k];
                    top += 1;
                }
            }
        }
    }
}

/// The binary tree as 4-wide nodes: each takes its node's two children and opens the largest
/// interior one among them until it holds four.
fn collapse(nodes: &[Node]) -> Vec<Wide> {
    let empty = Bounds::EMPTY;
    let mut wide = Vec::with_capacity(nodes.len() / 2 + 1);
    // (binary node, wide slot to fill)
    let mut todo = vec![(0usize, 0usize)];
    wide.push(Wide { lo: [f32x4::splat(0.0); 3], hi: [f32x4::splat(0.0); 3], child: [0; 4], count: [0; 4], used: 0 });
    while let Some((b, w)) = todo.pop() {
        // A binary leaf has no right child (an interior node's is never the root, 0).
        let leaf = |k: usize| nodes[k].right == 0;
        let mut kids: Vec<usize> = if leaf(b) { vec![b] } else { vec![nodes[b].first as usize, nodes[b].right as usize] };
        while kids.len() < 4 {
            let open = kids
                .iter()
                .enumerate()
                .filter(|(_, &k)| !leaf(k))
                .max_by(|a, c| area(&nodes[*a.1]).total_cmp(&area(&nodes[*c.1])))
                .map(|(i, _)| i);
            let Some(i) = open else { break };
            let k = kids.swap_remove(i);
            kids.push(nodes[k].first as usize);
            kids.push(nodes[k].right as usize);
        }
        let (mut lo, mut hi) = ([[empty.lo[0]; 4]; 3], [[empty.hi[0]; 4]; 3]);
        let (mut child, mut count) = ([0u32; 4], [0u32; 4]);
        for (slot, &k) in kids.iter().enumerate() {
            for c in 0..3 {
                lo[c][slot] = nodes[k].lo[c];
                hi[c][slot] = nodes[k].hi[c];
            }
            if leaf(k) {
                child[slot] = nodes[k].first;
                count[slot] = nodes[k].count;
            } else {
                child[slot] = wide.len() as u32;
                todo.push((k, wide.len()));
                wide.push(Wide { lo: [f32x4::splat(0.0); 3], hi: [f32x4::splat(0.0); 3], child: [0; 4], count: [0; 4], used: 0 });
            }
        }
        wide[w] = Wide { lo: lo.map(f32x4::new), hi: hi.map(f32x4::new), child, count, used: (1 << kids.len()) - 1 };
    }
    wide
}

fn area(n: &Node) -> f32 {
    Bounds { lo: n.lo, hi: n.hi }.area()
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
        let (nodes, _) = binary(&v);
        let biggest = nodes.iter().filter(|n| n.count > 0).map(|n| n.count).max().unwrap();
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
