//! A bounding-volume hierarchy over the triangles of a closed mesh, built by
//! the binned surface-area heuristic (Wald 2007, "On fast construction of
//! SAH-based bounding volume hierarchies"), traversed front to back, with the
//! watertight ray–triangle test of Woop, Benthin & Wald 2013 ("Watertight
//! ray/triangle intersection", JCGT 2(1)).
//!
//! Watertightness: the test evaluates the three edge functions of the sheared
//! triangle in the ray's own frame; an edge shared by two triangles gives the
//! same value (with opposite sign) for both, and a ray is accepted when all
//! three have the same sign *or are zero*. A ray through an edge or a vertex
//! therefore hits at least one of the triangles around it, never none. (The
//! paper's double-precision fallback for exactly-zero edge functions is moot:
//! we are in f64 already and zero counts as inside.)
//!
//! Node boxes are tested with the slab method, the far distance widened by a
//! few ulps (pbrt-v4 §6.8.2: 1 + 2γ₃) so that rounding never culls a box the
//! ray touches.

use glam::DVec3;

use crate::SurfaceTag;

#[derive(Debug, Clone, Copy)]
struct Tri {
    v: [DVec3; 3],
    /// Outward unit normal.
    n: DVec3,
    tag: SurfaceTag,
}

#[derive(Debug, Clone, Copy)]
struct Node {
    lo: DVec3,
    hi: DVec3,
    /// Leaf: first triangle; inner: index of the second child (the first
    /// child follows this node).
    offset: u32,
    /// Triangles in a leaf; 0 for an inner node.
    count: u16,
    /// Split axis of an inner node (children visited near side first).
    axis: u8,
}

/// A triangle BVH; see the module doc.
#[derive(Debug, Clone)]
pub struct Bvh {
    tris: Vec<Tri>,
    nodes: Vec<Node>,
}

/// What [`Bvh::intersect`] finds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TriHit {
    /// Distance along the ray, mm; 0 for a triangle left just behind the origin.
    pub t: f64,
    /// The barycentric point on the triangle.
    pub point: DVec3,
    /// Outward unit normal of the triangle.
    pub normal: DVec3,
    /// The triangle's surface.
    pub tag: SurfaceTag,
    /// Index of the triangle in the BVH's own (reordered) triangle list, not in the mesh's.
    pub triangle: u32,
}

/// Depth below which SAH and surface splits are used.
const SAH_DEPTH: usize = 48;
/// Traversal stack size (≥ SAH_DEPTH + 32 + 1).
const STACK: usize = 96;
const LEAF_MAX: usize = 4;
const BINS: usize = 16;
/// pbrt's 1 + 2γ₃ for f64, rounded up generously.
const BOX_FAR_SCALE: f64 = 1.0 + 8.0 * f64::EPSILON;

#[derive(Clone, Copy)]
struct Aabb {
    lo: DVec3,
    hi: DVec3,
}

impl Aabb {
    const EMPTY: Aabb = Aabb {
        lo: DVec3::splat(f64::INFINITY),
        hi: DVec3::splat(f64::NEG_INFINITY),
    };
    fn grow(&mut self, p: DVec3) {
        self.lo = self.lo.min(p);
        self.hi = self.hi.max(p);
    }
    fn merge(&mut self, b: &Aabb) {
        self.lo = self.lo.min(b.lo);
        self.hi = self.hi.max(b.hi);
    }
    fn area(&self) -> f64 {
        let d = self.hi - self.lo;
        if d.x < 0.0 {
            return 0.0;
        }
        2.0 * (d.x * d.y + d.y * d.z + d.z * d.x)
    }
}

impl Bvh {
    /// Builds the hierarchy. `triangles` index `vertices`; normals are the
    /// normalised (v1 − v0) × (v2 − v0).
    pub fn build(vertices: &[DVec3], triangles: &[[u32; 3]], tags: &[SurfaceTag]) -> Bvh {
        let mut tris: Vec<Tri> = triangles
            .iter()
            .zip(tags)
            .map(|(t, tag)| {
                let v = t.map(|i| vertices[i as usize]);
                let n = (v[1] - v[0]).cross(v[2] - v[0]).normalize_or_zero();
                Tri { v, n, tag: *tag }
            })
            .collect();
        let mut order: Vec<u32> = (0..tris.len() as u32).collect();
        let boxes: Vec<Aabb> = tris
            .iter()
            .map(|t| {
                let mut b = Aabb::EMPTY;
                t.v.iter().for_each(|p| b.grow(*p));
                b
            })
            .collect();
        let centroids: Vec<DVec3> = boxes.iter().map(|b| (b.lo + b.hi) * 0.5).collect();
        let mut nodes = Vec::with_capacity(2 * tris.len() / LEAF_MAX + 1);
        if !tris.is_empty() {
            let tag_values: Vec<u8> = tags.iter().map(|t| t.value()).collect();
            build_node(
                &mut nodes,
                &mut order,
                0,
                &boxes,
                &centroids,
                &tag_values,
                0,
            );
        }
        tris = order.iter().map(|&i| tris[i as usize]).collect();
        Bvh { tris, nodes }
    }

    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.tris.len()
    }

    /// Number of nodes (inner and leaf).
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// Bounds of all triangles.
    pub fn bounds(&self) -> (DVec3, DVec3) {
        self.nodes
            .first()
            .map(|n| (n.lo, n.hi))
            .unwrap_or((DVec3::ZERO, DVec3::ZERO))
    }

    /// Nearest triangle with t in (0, t_max] along `origin + t dir`; a
    /// triangle the ray leaves through (dir · n > 0) at t ∈ [−tau, 0] counts
    /// at t = 0 (see `Body::intersect`).
    pub fn intersect(&self, origin: DVec3, dir: DVec3, t_max: f64, tau: f64) -> Option<TriHit> {
        if self.nodes.is_empty() {
            return None;
        }
        let wr = WatertightRay::new(origin, dir);
        // Zero components become ±1e-300 so that 0 · ∞ never makes a NaN.
        let safe = |d: f64| {
            if d.abs() < 1e-300 {
                1e-300f64.copysign(d)
            } else {
                d
            }
        };
        let inv = DVec3::new(1.0 / safe(dir.x), 1.0 / safe(dir.y), 1.0 / safe(dir.z));
        let mut best: Option<(f64, u32, [f64; 3])> = None;
        let mut t_best = t_max;
        // (node, entry distance of its box)
        let mut stack = [(0u32, 0.0f64); STACK];
        let mut sp = 0usize;
        let mut idx = 0u32;
        box_hit(&self.nodes[0], origin, inv, t_best, tau)?;
        loop {
            let node = &self.nodes[idx as usize];
            if node.count > 0 {
                let first = node.offset as usize;
                for (k, tri) in self.tris[first..first + node.count as usize]
                    .iter()
                    .enumerate()
                {
                    if let Some((t, b)) = wr.hit(tri, t_best, tau, dir) {
                        t_best = t;
                        best = Some((t, (first + k) as u32, b));
                    }
                }
            } else {
                // Visit the child whose box the ray enters first.
                let (l, r) = (idx + 1, node.offset);
                let hl = box_hit(&self.nodes[l as usize], origin, inv, t_best, tau);
                let hr = box_hit(&self.nodes[r as usize], origin, inv, t_best, tau);
                match (hl, hr) {
                    (Some(a), Some(b)) => {
                        let (near, far, t_far) = if a <= b { (l, r, b) } else { (r, l, a) };
                        stack[sp] = (far, t_far);
                        sp += 1;
                        idx = near;
                        continue;
                    }
                    (Some(_), None) => {
                        idx = l;
                        continue;
                    }
                    (None, Some(_)) => {
                        idx = r;
                        continue;
                    }
                    (None, None) => {}
                }
            }
            // Pop the next node still in front of the best hit.
            loop {
                if sp == 0 {
                    return self.finish(best);
                }
                sp -= 1;
                if stack[sp].1 <= t_best {
                    idx = stack[sp].0;
                    break;
                }
            }
        }
    }

    fn finish(&self, best: Option<(f64, u32, [f64; 3])>) -> Option<TriHit> {
        let (t, i, b) = best?;
        let tri = &self.tris[i as usize];
        let point = tri.v[0] * b[0] + tri.v[1] * b[1] + tri.v[2] * b[2];
        Some(TriHit {
            t,
            point,
            normal: tri.n,
            tag: tri.tag,
            triangle: i,
        })
    }
}

/// Entry distance of the ray into the node's box if it meets it within
/// [−tau, t_max] (far end widened by a few ulps), else None.
#[inline]
fn box_hit(n: &Node, o: DVec3, inv: DVec3, t_max: f64, tau: f64) -> Option<f64> {
    #[inline]
    fn mn(a: f64, b: f64) -> f64 {
        if a < b {
            a
        } else {
            b
        }
    }
    #[inline]
    fn mx(a: f64, b: f64) -> f64 {
        if a > b {
            a
        } else {
            b
        }
    }
    let t0 = (n.lo - o) * inv;
    let t1 = (n.hi - o) * inv;
    let t_near = mx(mx(mn(t0.x, t1.x), mn(t0.y, t1.y)), mx(mn(t0.z, t1.z), -tau));
    let t_far = mn(
        mn(mx(t0.x, t1.x), mx(t0.y, t1.y)),
        mn(mx(t0.z, t1.z), t_max),
    );
    let t_far = t_far + t_far.abs() * (BOX_FAR_SCALE - 1.0);
    (t_near <= t_far).then_some(t_near)
}

fn build_node(
    nodes: &mut Vec<Node>,
    order: &mut [u32],
    first: usize,
    boxes: &[Aabb],
    cents: &[DVec3],
    tags: &[u8],
    depth: usize,
) -> usize {
    let mut bb = Aabb::EMPTY;
    let mut cb = Aabb::EMPTY;
    for &i in order.iter() {
        bb.merge(&boxes[i as usize]);
        cb.grow(cents[i as usize]);
    }
    // Pad by far more than the exit tolerance so a box never culls a face
    // the origin lies on.
    let pad = DVec3::splat(1e-12 * bb.lo.abs().max(bb.hi.abs()).max_element() + 1e-14);
    let me = nodes.len();
    nodes.push(Node {
        lo: bb.lo - pad,
        hi: bb.hi + pad,
        offset: first as u32,
        count: order.len() as u16,
        axis: 0,
    });
    if order.len() <= LEAF_MAX {
        return me;
    }
    // Surfaces first: while a node holds several tags, split the lowest tag
    // off the rest. Rays from inside a flat cap then descend into one flat
    // sub-tree per surface instead of boxes that span top and bottom.
    let t0 = tags[order[0] as usize];
    if depth < SAH_DEPTH && order.iter().any(|&i| tags[i as usize] != t0) {
        let low = order.iter().map(|&i| tags[i as usize]).min().unwrap_or(0);
        let mut m = 0;
        for k in 0..order.len() {
            if tags[order[k] as usize] == low {
                order.swap(k, m);
                m += 1;
            }
        }
        let (left, right) = order.split_at_mut(m);
        build_node(nodes, left, first, boxes, cents, tags, depth + 1);
        let second = build_node(nodes, right, first + m, boxes, cents, tags, depth + 1);
        nodes[me].offset = second as u32;
        nodes[me].count = 0;
        return me;
    }
    // Binned SAH over the centroid bounds.
    let ext = cb.hi - cb.lo;
    let mut best: Option<(f64, usize, usize)> = None; // (cost, axis, split bin)
    for axis in 0..3 {
        if ext[axis] <= 0.0 {
            continue;
        }
        let mut bin_box = [Aabb::EMPTY; BINS];
        let mut bin_n = [0usize; BINS];
        let scale = BINS as f64 / ext[axis];
        for &i in order.iter() {
            let b = (((cents[i as usize][axis] - cb.lo[axis]) * scale) as usize).min(BINS - 1);
            bin_n[b] += 1;
            bin_box[b].merge(&boxes[i as usize]);
        }
        let mut right_area = [0.0; BINS];
        let mut right_n = [0usize; BINS];
        let (mut acc, mut n) = (Aabb::EMPTY, 0);
        for b in (1..BINS).rev() {
            acc.merge(&bin_box[b]);
            n += bin_n[b];
            right_area[b] = acc.area();
            right_n[b] = n;
        }
        let (mut acc, mut n) = (Aabb::EMPTY, 0);
        for b in 0..BINS - 1 {
            acc.merge(&bin_box[b]);
            n += bin_n[b];
            if n == 0 || right_n[b + 1] == 0 {
                continue;
            }
            let cost = acc.area() * n as f64 + right_area[b + 1] * right_n[b + 1] as f64;
            if best.is_none_or(|(c, _, _)| cost < c) {
                best = Some((cost, axis, b + 1));
            }
        }
    }
    let leaf_cost = bb.area() * order.len() as f64;
    // Below SAH_DEPTH only median splits: the depth (and the traversal
    // stack) stays ≤ SAH_DEPTH + log2(n) < STACK.
    let best = if depth < SAH_DEPTH { best } else { None };
    let mid = match best {
        Some((cost, axis, split)) if cost < leaf_cost => {
            let scale = BINS as f64 / ext[axis];
            let lo = cb.lo[axis];
            let is_left = |i: &u32| {
                (((cents[*i as usize][axis] - lo) * scale) as usize).min(BINS - 1) < split
            };
            let mut m = 0;
            for k in 0..order.len() {
                if is_left(&order[k]) {
                    order.swap(k, m);
                    m += 1;
                }
            }
            nodes[me].axis = axis as u8;
            m
        }
        Some(_) if order.len() <= 16 => return me,
        _ => {
            // All centroids coincide (or SAH refuses with many triangles):
            // split in the middle of the order along the longest axis.
            let axis = if ext.x >= ext.y && ext.x >= ext.z {
                0
            } else if ext.y >= ext.z {
                1
            } else {
                2
            };
            order.sort_by(|a, b| cents[*a as usize][axis].total_cmp(&cents[*b as usize][axis]));
            nodes[me].axis = axis as u8;
            order.len() / 2
        }
    };
    let (left, right) = order.split_at_mut(mid);
    build_node(nodes, left, first, boxes, cents, tags, depth + 1);
    let second = build_node(nodes, right, first + mid, boxes, cents, tags, depth + 1);
    nodes[me].offset = second as u32;
    nodes[me].count = 0;
    me
}

/// Per-ray constants of the watertight test: the axis kz of the largest
/// |dir| component, kx, ky the others (swapped when dir[kz] < 0 to keep the
/// winding), and the shear that maps dir onto +z.
struct WatertightRay {
    o: DVec3,
    k: [usize; 3],
    s: [f64; 3],
}

impl WatertightRay {
    fn new(o: DVec3, d: DVec3) -> Self {
        let a = d.abs();
        let kz = if a.x >= a.y && a.x >= a.z {
            0
        } else if a.y >= a.z {
            1
        } else {
            2
        };
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        if d[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        let sz = 1.0 / d[kz];
        WatertightRay {
            o,
            k: [kx, ky, kz],
            s: [d[kx] * sz, d[ky] * sz, sz],
        }
    }

    /// (t, barycentrics) for t in (0, t_max], or t = 0 for an exit at
    /// t ∈ [−tau, 0].
    #[inline]
    fn hit(&self, tri: &Tri, t_max: f64, tau: f64, dir: DVec3) -> Option<(f64, [f64; 3])> {
        let [kx, ky, kz] = self.k;
        let [sx, sy, sz] = self.s;
        let a = tri.v[0] - self.o;
        let b = tri.v[1] - self.o;
        let c = tri.v[2] - self.o;
        let (ax, ay) = (a[kx] - sx * a[kz], a[ky] - sy * a[kz]);
        let (bx, by) = (b[kx] - sx * b[kz], b[ky] - sy * b[kz]);
        let (cx, cy) = (c[kx] - sx * c[kz], c[ky] - sy * c[kz]);
        let u = cx * by - cy * bx;
        let v = ax * cy - ay * cx;
        let w = bx * ay - by * ax;
        if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
            return None;
        }
        let det = u + v + w;
        if det == 0.0 {
            return None;
        }
        let t_scaled = u * (sz * a[kz]) + v * (sz * b[kz]) + w * (sz * c[kz]);
        let mut t = t_scaled / det;
        if !(t > 0.0 && t <= t_max) {
            if t >= -tau && t <= 0.0 && tri.n.dot(dir) > 0.0 {
                t = 0.0;
            } else {
                return None;
            }
        }
        let inv = 1.0 / det;
        Some((t, [u * inv, v * inv, w * inv]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deep_pathological_trees_stay_within_the_stack() {
        // Squares facing +x at x = 1.2^-k: SAH peels them off a few at a
        // time, which would make the tree ~k deep without the depth limit.
        let mut v = Vec::new();
        let mut t = Vec::new();
        for k in 0..400u32 {
            let x = 1.2f64.powi(-(k as i32));
            let b = v.len() as u32;
            v.extend([
                DVec3::new(x, -1.0, -1.0),
                DVec3::new(x, 1.0, -1.0),
                DVec3::new(x, 1.0, 1.0),
                DVec3::new(x, -1.0, 1.0),
            ]);
            t.push([b, b + 1, b + 2]);
            t.push([b, b + 2, b + 3]);
        }
        let tags = vec![SurfaceTag::Surface; t.len()];
        let bvh = Bvh::build(&v, &t, &tags);
        for k in [0i32, 10, 100, 399] {
            let x = 1.2f64.powi(-k);
            let h = bvh
                .intersect(
                    DVec3::new(x * 1.1, 0.1, 0.2),
                    DVec3::NEG_X,
                    f64::INFINITY,
                    0.0,
                )
                .unwrap();
            assert!((h.point.x - x).abs() <= 1e-9 * x, "k={k}: {h:?}");
        }
        let h = bvh
            .intersect(DVec3::new(-1.0, 0.3, 0.3), DVec3::X, f64::INFINITY, 0.0)
            .unwrap();
        // All planes below x ≈ 1e-16 are at t = 1 to rounding: any of them.
        assert!(h.t == 1.0 && h.point.x < 1e-15, "{h:?}");
    }

    #[test]
    fn finds_the_nearest_of_many() {
        // A stack of unit squares at z = 0, 1, …, 49 (two triangles each).
        let mut v = Vec::new();
        let mut t = Vec::new();
        for k in 0..50u32 {
            let z = k as f64;
            let b = v.len() as u32;
            v.extend([
                DVec3::new(0.0, 0.0, z),
                DVec3::new(1.0, 0.0, z),
                DVec3::new(1.0, 1.0, z),
                DVec3::new(0.0, 1.0, z),
            ]);
            t.push([b, b + 1, b + 2]);
            t.push([b, b + 2, b + 3]);
        }
        let tags = vec![SurfaceTag::Surface; t.len()];
        let bvh = Bvh::build(&v, &t, &tags);
        let h = bvh
            .intersect(DVec3::new(0.3, 0.6, 10.5), DVec3::Z, f64::INFINITY, 0.0)
            .unwrap();
        assert!((h.t - 0.5).abs() < 1e-14, "{h:?}");
        let h = bvh
            .intersect(DVec3::new(0.3, 0.6, 10.5), DVec3::NEG_Z, f64::INFINITY, 0.0)
            .unwrap();
        assert!(
            (h.t - 0.5).abs() < 1e-14 && (h.point.z - 10.0).abs() < 1e-14,
            "{h:?}"
        );
        assert!(bvh
            .intersect(DVec3::new(0.3, 0.6, 10.5), DVec3::Z, 0.4, 0.0)
            .is_none());
        // Through the shared diagonal: still hit.
        let h = bvh
            .intersect(DVec3::new(0.5, 0.5, 60.0), DVec3::NEG_Z, f64::INFINITY, 0.0)
            .unwrap();
        assert!((h.t - 11.0).abs() < 1e-13);
    }
}
