//! The reflector cup as a tagged, open triangle surface (body 2 of a scene
//! PLY): the conical wall (`ReflectorWall`) and the floor around the die
//! (`Substrate`), every face pointing into the cup, where the light is.
//!
//! # Triangulation (mirrored by `pipelines/mesh_trimesh.py`)
//! - **Wall**: the foot ring (radius r₀ at z = 0) and the rim ring (r₁ at
//!   z = h), N = `segments` vertices each at φ_j = 2π j / N as for the cap
//!   (so a frustum cap that fills the cup has the same vertices), and one
//!   band of 2N triangles (b_j, t_{j+1}, b_{j+1}), (b_j, t_j, t_{j+1}).
//! - **Floor** (z = 0, normals +z): without a die a fan of N triangles
//!   from the centre on the foot ring. With a die of footprint w × d, the
//!   annulus between the foot ring and the footprint rectangle: an inner
//!   vertex on the rectangle at each azimuth φ_j (the point of the ray φ_j on
//!   the rectangle's boundary, a corner when the ray meets one), plus each
//!   corner strictly between two azimuths. Sector j (φ_j … φ_{j+1}) is the
//!   polygon o_j, o_{j+1}, q_m, …, q_0 (outer vertices o, inner chain q from
//!   φ_j to φ_{j+1}); it is cut into the triangle (o_j, o_{j+1}, q_s), s the
//!   first corner of the chain (0 without one), and the fans
//!   (o_j, q_{i+1}, q_i) for i < s, (o_{j+1}, q_{i+1}, q_i) for i ≥ s.
//!
//! The surface is open at the top (the opening) and around the die's
//! footprint: it is not a volume. Closed by those two loops (the opening
//! disk and the footprint, which the die covers) it bounds the cup's
//! interior ([`TaggedMesh::check_cup_surface`]); its volume is the inscribed
//! N-gon frustum (h/3)(A₀ + A₁ + √(A₀A₁)), A = (N/2) r² sin(2π/N).

use std::collections::HashMap;

use glam::DVec3;

use super::{disk, ring, MeshResolution, TaggedMesh};
use crate::cone::Cup;
use crate::{GeometryError, SurfaceTag};

/// Meshes the reflector cup: its wall and its floor around a die of
/// footprint `die_footprint_mm` (centred; `None`: no die), `segments`
/// vertices round (see the module doc).
pub fn mesh_cup(
    cup: &Cup,
    die_footprint_mm: Option<[f64; 2]>,
    segments: u32,
) -> Result<TaggedMesh, GeometryError> {
    let cup = Cup::new(cup.bottom_radius_mm, cup.top_radius_mm, cup.height_mm)?;
    let n = MeshResolution::new(segments, 1)?.segments;
    let mut m = TaggedMesh::default();
    let foot = ring(&mut m.vertices, n, cup.bottom_radius_mm, 0.0);
    let rim = ring(&mut m.vertices, n, cup.top_radius_mm, cup.height_mm);
    for j in 0..n as usize {
        let k = (j + 1) % n as usize;
        m.triangles.push([foot[j], rim[k], foot[k]]);
        m.triangles.push([foot[j], rim[j], rim[k]]);
        m.tags
            .extend([SurfaceTag::ReflectorWall, SurfaceTag::ReflectorWall]);
    }
    match die_footprint_mm {
        None => disk(
            &mut m,
            &foot,
            cup.bottom_radius_mm,
            0.0,
            1,
            true,
            SurfaceTag::Substrate,
        ),
        Some(size) => floor_around_die(&mut m, &foot, cup.bottom_radius_mm, size, n)?,
    }
    Ok(m)
}

/// The floor annulus between the foot ring and the die's footprint.
fn floor_around_die(
    m: &mut TaggedMesh,
    foot: &[u32],
    r0: f64,
    size_mm: [f64; 2],
    n: u32,
) -> Result<(), GeometryError> {
    let (hx, hy) = (0.5 * size_mm[0], 0.5 * size_mm[1]);
    if !(hx.is_finite() && hy.is_finite() && hx > 0.0 && hy > 0.0) {
        return Err(GeometryError::InvalidShape(format!(
            "die.size_mm = [{}, {}] must be positive lengths in mm",
            size_mm[0], size_mm[1]
        )));
    }
    let too_coarse = || {
        GeometryError::InvalidShape(format!(
            "the die (die.size_mm = [{}, {}]) reaches outside the cup's floor as meshed with \
             cap.segments = {n} (a {n}-gon of radius reflector.bottom_radius_mm = {r0}): \
             give more cap.segments or a wider cup",
            size_mm[0], size_mm[1]
        ))
    };
    let outer: Vec<DVec3> = foot.iter().map(|&i| m.vertices[i as usize]).collect();
    let corners = [
        DVec3::new(hx, hy, 0.0),
        DVec3::new(-hx, hy, 0.0),
        DVec3::new(-hx, -hy, 0.0),
        DVec3::new(hx, -hy, 0.0),
    ];
    let cross = |a: DVec3, b: DVec3| a.x * b.y - a.y * b.x;
    let nu = n as usize;
    // Every corner strictly inside the foot polygon.
    for c in corners {
        for j in 0..nu {
            let (a, b) = (outer[j], outer[(j + 1) % nu]);
            if cross(b - a, c - a) <= 1e-9 * r0 * r0 {
                return Err(too_coarse());
            }
        }
    }
    let same = |a: DVec3, b: DVec3| (a - b).length() <= 1e-12 * r0;
    // The footprint's boundary point on the ray of each azimuth.
    let inner: Vec<DVec3> = outer
        .iter()
        .map(|o| {
            let (ux, uy) = (o.x / r0, o.y / r0);
            let sx = if ux != 0.0 {
                hx / ux.abs()
            } else {
                f64::INFINITY
            };
            let sy = if uy != 0.0 {
                hy / uy.abs()
            } else {
                f64::INFINITY
            };
            let p = DVec3::new(ux, uy, 0.0) * sx.min(sy);
            corners.into_iter().find(|c| same(*c, p)).unwrap_or(p)
        })
        .collect();
    let inner_ids: Vec<u32> = inner
        .iter()
        .map(|p| {
            m.vertices.push(*p);
            m.vertices.len() as u32 - 1
        })
        .collect();
    let mut corner_ids: HashMap<usize, u32> = HashMap::new();
    let tag = SurfaceTag::Substrate;
    for j in 0..nu {
        let k = (j + 1) % nu;
        let (dj, dk) = (outer[j], outer[k]);
        // The inner chain q_0 = inner_j, corners by azimuth, q_m = inner_k.
        let mut between: Vec<(f64, usize)> = corners
            .iter()
            .enumerate()
            .filter(|(_, c)| {
                cross(dj, **c) > 0.0
                    && cross(**c, dk) > 0.0
                    && !same(**c, inner[j])
                    && !same(**c, inner[k])
            })
            .map(|(ci, c)| (c.y.atan2(c.x) - dj.y.atan2(dj.x), ci))
            .map(|(a, ci)| (a.rem_euclid(std::f64::consts::TAU), ci))
            .collect();
        between.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut chain = vec![inner_ids[j]];
        for (_, ci) in &between {
            let id = *corner_ids.entry(*ci).or_insert_with(|| {
                m.vertices.push(corners[*ci]);
                m.vertices.len() as u32 - 1
            });
            chain.push(id);
        }
        chain.push(inner_ids[k]);
        let s = if between.is_empty() { 0 } else { 1 };
        let (oj, ok) = (foot[j], foot[k]);
        m.triangles.push([oj, ok, chain[s]]);
        m.tags.push(tag);
        for i in 0..chain.len() - 1 {
            let o = if i < s { oj } else { ok };
            m.triangles.push([o, chain[i + 1], chain[i]]);
            m.tags.push(tag);
        }
    }
    // The annulus is covered once: every floor face up, and their areas
    // sum to the polygon's minus the footprint's.
    let polygon = 0.5 * n as f64 * r0 * r0 * (std::f64::consts::TAU / n as f64).sin();
    let want = polygon - 4.0 * hx * hy;
    let mut sum = 0.0;
    for (i, t) in m.triangles.iter().enumerate() {
        if m.tags[i] != tag {
            continue;
        }
        let [a, b, c] = t.map(|q| m.vertices[q as usize]);
        let z = (b - a).cross(c - a).z;
        if z <= 0.0 {
            return Err(too_coarse());
        }
        sum += 0.5 * z;
    }
    if (sum - want).abs() > 1e-9 * polygon {
        return Err(too_coarse());
    }
    Ok(())
}

impl TaggedMesh {
    /// Checks that the mesh is a valid open cup surface, its faces pointing
    /// into the cup, and returns the volume it encloses: closed by a fan
    /// over each of its boundary loops (the opening, the die's footprint),
    /// and turned outward, it must pass [`TaggedMesh::check_closed_oriented`]
    /// (no holes but those loops, consistent orientation, manifold, pointing
    /// into the enclosed volume).
    pub fn check_cup_surface(&self) -> Result<f64, GeometryError> {
        let closed = self.closed_by_its_loops()?;
        closed.check_closed_oriented().map_err(|e| match e {
            GeometryError::InvalidMesh(m) => {
                GeometryError::InvalidMesh(format!("the cup closed by its openings: {m}"))
            }
            other => other,
        })?;
        Ok(closed.volume())
    }

    /// The mesh with every face flipped and a fan from the centroid over
    /// each boundary loop (tagged `Surface`).
    fn closed_by_its_loops(&self) -> Result<TaggedMesh, GeometryError> {
        let bad = |m: String| Err(GeometryError::InvalidMesh(m));
        if self.triangles.is_empty() {
            return bad("the cup surface is empty (no triangles)".into());
        }
        let nv = self.vertices.len() as u32;
        if let Some(k) = self.triangles.iter().flatten().find(|k| **k >= nv) {
            return bad(format!(
                "a triangle refers to vertex {k}, but there are only {nv} vertices"
            ));
        }
        let mut directed: HashMap<(u32, u32), ()> = HashMap::new();
        for t in &self.triangles {
            for e in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                directed.insert(e, ());
            }
        }
        // Boundary edges a → b (no b → a); one leaving each boundary vertex.
        let mut next: HashMap<u32, u32> = HashMap::new();
        let mut boundary: Vec<(u32, u32)> = directed
            .keys()
            .filter(|(a, b)| !directed.contains_key(&(*b, *a)))
            .copied()
            .collect();
        boundary.sort_unstable();
        for &(a, b) in &boundary {
            if next.insert(a, b).is_some() {
                return bad(format!(
                    "vertex {a} has two boundary edges leaving it: the cup surface is not manifold there"
                ));
            }
        }
        let mut out = self.clone();
        for t in &mut out.triangles {
            t.swap(1, 2);
        }
        let mut done: HashMap<u32, ()> = HashMap::new();
        for &(start, _) in &boundary {
            if done.contains_key(&start) {
                continue;
            }
            let mut lp = vec![start];
            let mut v = start;
            loop {
                done.insert(v, ());
                let Some(&w) = next.get(&v) else {
                    return bad(format!("the boundary through vertex {v} is not a loop"));
                };
                if w == start {
                    break;
                }
                if done.contains_key(&w) || lp.len() > boundary.len() {
                    return bad(format!(
                        "the boundary through vertex {w} is not a simple loop"
                    ));
                }
                lp.push(w);
                v = w;
            }
            let c = lp
                .iter()
                .fold(DVec3::ZERO, |s, &i| s + self.vertices[i as usize])
                / lp.len() as f64;
            let ci = out.vertices.len() as u32;
            out.vertices.push(c);
            for i in 0..lp.len() {
                let (a, b) = (lp[i], lp[(i + 1) % lp.len()]);
                out.triangles.push([a, b, ci]);
                out.tags.push(SurfaceTag::Surface);
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cup() -> Cup {
        Cup::new(1.25, 1.6, 0.4).unwrap()
    }

    fn frustum_polygon_volume(c: &Cup, n: u32) -> f64 {
        let a = |r: f64| 0.5 * n as f64 * r * r * (std::f64::consts::TAU / n as f64).sin();
        let (a0, a1) = (a(c.bottom_radius_mm), a(c.top_radius_mm));
        c.height_mm / 3.0 * (a0 + a1 + (a0 * a1).sqrt())
    }

    #[test]
    fn the_cup_closes_into_the_inscribed_frustum() {
        for (die, n) in [
            (None, 3),
            (None, 64),
            (Some([1.0, 1.0]), 8),
            (Some([1.0, 1.0]), 256),
            (Some([1.2, 0.4]), 7),
            (Some([1.2, 0.4]), 100),
            (Some([0.3, 1.1]), 5),
        ] {
            let m = mesh_cup(&cup(), die, n).unwrap_or_else(|e| panic!("{die:?} {n}: {e}"));
            let v = m
                .check_cup_surface()
                .unwrap_or_else(|e| panic!("{die:?} {n}: {e}"));
            let want = frustum_polygon_volume(&cup(), n);
            assert!((v / want - 1.0).abs() < 1e-12, "{die:?} {n}: {v} vs {want}");
            // Wall normals point into the cup (towards the axis), the floor's up.
            for (i, t) in m.triangles.iter().enumerate() {
                let [a, b, c] = t.map(|q| m.vertices[q as usize]);
                let nrm = (b - a).cross(c - a);
                let mid = (a + b + c) / 3.0;
                match m.tags[i] {
                    SurfaceTag::ReflectorWall => assert!(nrm.dot(mid.with_z(0.0)) < 0.0),
                    SurfaceTag::Substrate => assert!(nrm.z > 0.0 && mid.z == 0.0),
                    t => panic!("unexpected tag {t:?}"),
                }
            }
        }
    }

    #[test]
    fn a_die_outside_the_coarse_floor_is_refused_and_defects_are_named() {
        let e = mesh_cup(&cup(), Some([1.7, 1.7]), 4)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("cap.segments") && e.contains("die.size_mm"),
            "{e}"
        );
        let good = mesh_cup(&cup(), Some([1.0, 1.0]), 16).unwrap();
        let mut flipped = good.clone();
        flipped.triangles[3].swap(0, 1);
        assert!(flipped.check_cup_surface().is_err());
        let mut outward = good.clone();
        for t in &mut outward.triangles {
            t.swap(1, 2);
        }
        let e = outward.check_cup_surface().unwrap_err().to_string();
        assert!(e.contains("inward"), "{e}");
    }
}
