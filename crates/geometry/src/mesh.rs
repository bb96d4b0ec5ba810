//! Tagged triangle meshes: meshing the analytic cap and die shapes with a
//! resolution, and validating that a mesh is closed and outward oriented.
//!
//! # Triangulation (mirrored by `pipelines/mesh_trimesh.py`)
//! N = `segments` vertices per ring at azimuth φ_j = 2π j / N (j = 0 … N−1,
//! counter-clockwise seen from +z, φ_0 on +x); M = `rings`.
//! - **Cylinder** (radius r, height h, base z = g): a top disk (tag
//!   `CapTop`), a bottom disk (`CapBottom`) and one band of 2N triangles
//!   between the two rim rings (`CapSide`). Each disk is a centre vertex plus
//!   rings of radius r k / M, k = 1 … M (ring M is the rim shared with the
//!   side): a fan of N triangles around the centre and 2N per band.
//! - **Dome** (base radius a, apex height h, sphere R, centre z_c): the curved
//!   surface (`CapTop`) is an apex vertex plus latitude rings at polar angle
//!   θ_k = θ_max k / M from the apex (cos θ_max = (R − h)/R), ring M being the
//!   base rim, put exactly at radius a, z = g; the base (`CapBottom`) is a disk
//!   on that rim as above. A dome has no `CapSide`.
//! - **Box** (cap or die): 8 corners, 2 triangles per face; cap faces tagged
//!   `CapTop` (+z), `CapBottom` (−z), `CapSide`; die faces `DieTop`,
//!   `DieBottom`, `DieSide`.
//!
//! Quads between two rings at the same azimuths are planar (isosceles
//! trapezoids), so areas and volume do not depend on the diagonal chosen: the
//! inscribed N-gon gives, for a cylinder, V = (N/2) r² sin(2π/N) h and a
//! relative faceting error of ≈ (2π/N)²/6.

use std::collections::HashMap;

use glam::DVec3;

use crate::shape::{Cap, CapShape, Die};
use crate::{GeometryError, SurfaceTag};

mod cup;
pub use cup::mesh_cup;

/// Mesh resolution of curved shapes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MeshResolution {
    /// Vertices per ring around the axis (≥ 3).
    pub segments: u32,
    /// Rings: disk rings (cylinder, dome base) and latitude rings (dome), ≥ 1.
    pub rings: u32,
}

impl Default for MeshResolution {
    fn default() -> Self {
        MeshResolution {
            segments: 256,
            rings: 16,
        }
    }
}

impl MeshResolution {
    /// The default resolution of a shape: 256 segments; 16 rings for flat
    /// disks (a cylinder or box: rings only shape the triangles), 64 for a
    /// dome, whose polar step then matches the azimuthal one (faceting
    /// error of the reference dome ≈ 1e-4).
    pub fn default_for(shape: &CapShape) -> Self {
        match shape {
            CapShape::Dome { .. } => MeshResolution {
                segments: 256,
                rings: 64,
            },
            _ => MeshResolution::default(),
        }
    }

    /// A resolution from scene keys: `segments` in 3..=65536, `rings` in 1..=16384.
    pub fn new(segments: u32, rings: u32) -> Result<Self, GeometryError> {
        if !(3..=1 << 16).contains(&segments) {
            return Err(GeometryError::InvalidShape(format!(
                "cap.segments must be between 3 and 65536, got {segments}"
            )));
        }
        if !(1..=1 << 14).contains(&rings) {
            return Err(GeometryError::InvalidShape(format!(
                "cap.rings must be between 1 and 16384, got {rings}"
            )));
        }
        Ok(MeshResolution { segments, rings })
    }
}

/// A triangle mesh whose faces carry a [`SurfaceTag`]. Triangles are
/// counter-clockwise seen from outside (outward normals).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TaggedMesh {
    /// Vertex positions, mm.
    pub vertices: Vec<DVec3>,
    /// Vertex indices of each triangle, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
    /// The surface of each triangle (one per triangle).
    pub tags: Vec<SurfaceTag>,
}

impl TaggedMesh {
    /// Signed volume Σ v0 · (v1 × v2) / 6, mm³ (positive when outward).
    pub fn volume(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| self.vertices[i as usize]);
                a.dot(b.cross(c))
            })
            .sum::<f64>()
            / 6.0
    }

    /// Area of each triangle, mm².
    pub fn triangle_area(&self, i: usize) -> f64 {
        let [a, b, c] = self.triangles[i].map(|k| self.vertices[k as usize]);
        0.5 * (b - a).cross(c - a).length()
    }

    /// Total area of the faces of each tag present, in tag order, mm².
    pub fn area_by_tag(&self) -> Vec<(SurfaceTag, f64)> {
        let mut sums = [0.0f64; SurfaceTag::ALL.len()];
        let mut seen = [false; SurfaceTag::ALL.len()];
        for (i, tag) in self.tags.iter().enumerate() {
            sums[*tag as usize] += self.triangle_area(i);
            seen[*tag as usize] = true;
        }
        SurfaceTag::ALL
            .into_iter()
            .filter(|t| seen[*t as usize])
            .map(|t| (t, sums[t as usize]))
            .collect()
    }

    /// Axis-aligned bounds (min, max); (0, 0) when empty.
    pub fn bounds(&self) -> (DVec3, DVec3) {
        let mut it = self.vertices.iter();
        let Some(first) = it.next() else {
            return (DVec3::ZERO, DVec3::ZERO);
        };
        it.fold((*first, *first), |(lo, hi), v| (lo.min(*v), hi.max(*v)))
    }

    /// The sub-mesh of the faces whose tag passes `keep` (unused vertices
    /// dropped, order kept).
    pub fn filter_tags(&self, keep: impl Fn(SurfaceTag) -> bool) -> TaggedMesh {
        self.select_faces(|_, t| keep(t))
    }

    /// The sub-mesh of the faces `keep(face index, tag)` selects (unused
    /// vertices dropped, order kept). Indices must be in range.
    pub fn select_faces(&self, mut keep: impl FnMut(usize, SurfaceTag) -> bool) -> TaggedMesh {
        let picked: Vec<usize> = (0..self.triangles.len())
            .filter(|&i| keep(i, self.tags[i]))
            .collect();
        let mut map = vec![u32::MAX; self.vertices.len()];
        for &i in &picked {
            for &k in &self.triangles[i] {
                map[k as usize] = 0;
            }
        }
        let mut out = TaggedMesh::default();
        for (k, m) in map.iter_mut().enumerate() {
            if *m == 0 {
                *m = out.vertices.len() as u32;
                out.vertices.push(self.vertices[k]);
            }
        }
        for &i in &picked {
            out.triangles
                .push(self.triangles[i].map(|k| map[k as usize]));
            out.tags.push(self.tags[i]);
        }
        out
    }

    /// Appends another mesh (indices shifted).
    pub fn append(&mut self, other: &TaggedMesh) {
        let base = self.vertices.len() as u32;
        self.vertices.extend_from_slice(&other.vertices);
        self.triangles
            .extend(other.triangles.iter().map(|t| t.map(|i| i + base)));
        self.tags.extend_from_slice(&other.tags);
    }

    /// Checks that the mesh is a valid closed body: non-empty, finite
    /// vertices, indices in range, no duplicate vertices, no zero-area faces,
    /// every edge shared by exactly two triangles that traverse it in opposite
    /// directions (closed, consistently oriented, manifold), and a positive
    /// signed volume (outward). The error names the first defect found.
    pub fn check_closed_oriented(&self) -> Result<(), GeometryError> {
        let bad = |m: String| Err(GeometryError::InvalidMesh(m));
        if self.triangles.is_empty() || self.vertices.is_empty() {
            return bad("the mesh is empty (no triangles)".into());
        }
        if self.tags.len() != self.triangles.len() {
            return bad(format!(
                "{} tags for {} triangles",
                self.tags.len(),
                self.triangles.len()
            ));
        }
        for (i, v) in self.vertices.iter().enumerate() {
            if !v.is_finite() {
                return bad(format!(
                    "vertex {i} is not finite: ({}, {}, {})",
                    v.x, v.y, v.z
                ));
            }
        }
        let n = self.vertices.len() as u32;
        for (i, t) in self.triangles.iter().enumerate() {
            if let Some(k) = t.iter().find(|k| **k >= n) {
                return bad(format!(
                    "triangle {i} refers to vertex {k}, but there are only {n} vertices"
                ));
            }
            if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
                return bad(format!(
                    "triangle {i} uses a vertex twice: {t:?} (degenerate face)"
                ));
            }
        }
        let mut seen: HashMap<[u64; 3], usize> = HashMap::with_capacity(self.vertices.len());
        for (i, v) in self.vertices.iter().enumerate() {
            // +0.0 folds -0.0 into 0.0.
            let key = [
                (v.x + 0.0).to_bits(),
                (v.y + 0.0).to_bits(),
                (v.z + 0.0).to_bits(),
            ];
            if let Some(j) = seen.insert(key, i) {
                return bad(format!(
                    "vertices {j} and {i} are duplicates at ({}, {}, {}): merge them so the faces share vertices",
                    v.x, v.y, v.z
                ));
            }
        }
        let (lo, hi) = self.bounds();
        let scale2 = (hi - lo).length_squared();
        for i in 0..self.triangles.len() {
            if self.triangle_area(i) <= 1e-14 * scale2 {
                return bad(format!(
                    "triangle {i} {:?} has zero area (degenerate face)",
                    self.triangles[i]
                ));
            }
        }
        let mut directed: HashMap<(u32, u32), usize> =
            HashMap::with_capacity(3 * self.triangles.len());
        for (i, t) in self.triangles.iter().enumerate() {
            for e in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                if let Some(j) = directed.insert(e, i) {
                    return bad(format!(
                        "triangles {j} and {i} both traverse edge {}→{} in the same direction: \
                         inconsistent orientation (a flipped face) or a non-manifold edge",
                        e.0, e.1
                    ));
                }
            }
        }
        for (&(a, b), &i) in &directed {
            if !directed.contains_key(&(b, a)) {
                return bad(format!(
                    "edge {a}–{b} of triangle {i} belongs to no other triangle: the mesh is not closed (a hole)"
                ));
            }
        }
        let v = self.volume();
        if v.is_nan() || v <= 0.0 {
            return bad(format!(
                "signed volume {v:e} mm³ is not positive: the faces point inward (flip the winding of every face)"
            ));
        }
        Ok(())
    }
}

pub(crate) fn ring(verts: &mut Vec<DVec3>, n: u32, rho: f64, z: f64) -> Vec<u32> {
    let base = verts.len() as u32;
    for j in 0..n {
        let phi = std::f64::consts::TAU * j as f64 / n as f64;
        let (s, c) = phi.sin_cos();
        verts.push(DVec3::new(rho * c, rho * s, z));
    }
    (base..base + n).collect()
}

/// Triangles between an outer and an inner ring (same azimuths), facing +z
/// (`up`) or −z. The outer→inner quad (o_j, o_j+1, i_j+1, i_j).
fn band(m: &mut TaggedMesh, outer: &[u32], inner: &[u32], up: bool, tag: SurfaceTag) {
    let n = outer.len();
    for j in 0..n {
        let k = (j + 1) % n;
        let (a, b, c, d) = (outer[j], outer[k], inner[k], inner[j]);
        if up {
            m.triangles.push([a, b, c]);
            m.triangles.push([a, c, d]);
        } else {
            m.triangles.push([a, c, b]);
            m.triangles.push([a, d, c]);
        }
        m.tags.push(tag);
        m.tags.push(tag);
    }
}

/// A fan around `centre` on `ring`, facing +z (`up`) or −z.
fn fan(m: &mut TaggedMesh, centre: u32, ring: &[u32], up: bool, tag: SurfaceTag) {
    let n = ring.len();
    for j in 0..n {
        let k = (j + 1) % n;
        m.triangles.push(if up {
            [centre, ring[j], ring[k]]
        } else {
            [centre, ring[k], ring[j]]
        });
        m.tags.push(tag);
    }
}

/// A flat disk at height z on the existing `rim` ring of radius `radius`.
fn disk(
    m: &mut TaggedMesh,
    rim: &[u32],
    radius: f64,
    z: f64,
    rings: u32,
    up: bool,
    tag: SurfaceTag,
) {
    let n = rim.len() as u32;
    let mut outer = rim.to_vec();
    for k in (1..rings).rev() {
        let inner = ring(&mut m.vertices, n, radius * k as f64 / rings as f64, z);
        band(m, &outer, &inner, up, tag);
        outer = inner;
    }
    let c = m.vertices.len() as u32;
    m.vertices.push(DVec3::new(0.0, 0.0, z));
    fan(m, c, &outer, up, tag);
}

/// Box [lo, hi] with the given top / bottom / side tags.
fn box_mesh(
    lo: DVec3,
    hi: DVec3,
    top: SurfaceTag,
    bottom: SurfaceTag,
    side: SurfaceTag,
) -> TaggedMesh {
    let v = |i: u32| {
        DVec3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        )
    };
    let mut m = TaggedMesh {
        vertices: (0..8).map(v).collect(),
        ..Default::default()
    };
    // Each face as a quad counter-clockwise seen from outside.
    let faces: [([u32; 4], SurfaceTag); 6] = [
        ([4, 5, 7, 6], top),
        ([0, 2, 3, 1], bottom),
        ([0, 1, 5, 4], side), // −y
        ([2, 6, 7, 3], side), // +y
        ([0, 4, 6, 2], side), // −x
        ([1, 3, 7, 5], side), // +x
    ];
    for (q, tag) in faces {
        m.triangles.push([q[0], q[1], q[2]]);
        m.triangles.push([q[0], q[2], q[3]]);
        m.tags.extend([tag, tag]);
    }
    m
}

/// Meshes the cap (see the module doc for the triangulation).
pub fn mesh_cap(cap: &Cap, res: MeshResolution) -> Result<TaggedMesh, GeometryError> {
    let cap = Cap::new(cap.shape, cap.gap_mm)?;
    let res = MeshResolution::new(res.segments, res.rings)?;
    let g = cap.gap_mm;
    let n = res.segments;
    let mut m = TaggedMesh::default();
    match cap.shape {
        CapShape::Cylinder { .. } | CapShape::Frustum { .. } => {
            let (r, rt, h) = match cap.shape {
                CapShape::Frustum {
                    bottom_radius_mm,
                    top_radius_mm,
                    height_mm,
                } => (bottom_radius_mm, top_radius_mm, height_mm),
                CapShape::Cylinder {
                    radius_mm,
                    height_mm,
                } => (radius_mm, radius_mm, height_mm),
                _ => unreachable!("matched above"),
            };
            let bottom = ring(&mut m.vertices, n, r, g);
            let top = ring(&mut m.vertices, n, rt, g + h);
            for j in 0..n as usize {
                let k = (j + 1) % n as usize;
                m.triangles.push([bottom[j], bottom[k], top[k]]);
                m.triangles.push([bottom[j], top[k], top[j]]);
                m.tags.extend([SurfaceTag::CapSide, SurfaceTag::CapSide]);
            }
            disk(&mut m, &top, rt, g + h, res.rings, true, SurfaceTag::CapTop);
            disk(
                &mut m,
                &bottom,
                r,
                g,
                res.rings,
                false,
                SurfaceTag::CapBottom,
            );
        }
        CapShape::Dome {
            radius_mm: a,
            height_mm: h,
        } => {
            let (big_r, zc) = cap.dome_sphere().expect("dome");
            let theta_max = ((big_r - h) / big_r).clamp(-1.0, 1.0).acos();
            let apex = 0u32;
            m.vertices.push(DVec3::new(0.0, 0.0, g + h));
            let mut upper: Option<Vec<u32>> = None;
            for k in 1..=res.rings {
                let lower = if k == res.rings {
                    ring(&mut m.vertices, n, a, g)
                } else {
                    let th = theta_max * k as f64 / res.rings as f64;
                    ring(&mut m.vertices, n, big_r * th.sin(), zc + big_r * th.cos())
                };
                match &upper {
                    None => fan(&mut m, apex, &lower, true, SurfaceTag::CapTop),
                    Some(up) => {
                        for j in 0..n as usize {
                            let q = (j + 1) % n as usize;
                            m.triangles.push([lower[j], lower[q], up[q]]);
                            m.triangles.push([lower[j], up[q], up[j]]);
                            m.tags.extend([SurfaceTag::CapTop, SurfaceTag::CapTop]);
                        }
                    }
                }
                upper = Some(lower);
            }
            let rim = upper.expect("rings ≥ 1");
            disk(&mut m, &rim, a, g, res.rings, false, SurfaceTag::CapBottom);
        }
        CapShape::Box { size_mm: s } => {
            m = box_mesh(
                DVec3::new(-s[0] / 2.0, -s[1] / 2.0, g),
                DVec3::new(s[0] / 2.0, s[1] / 2.0, g + s[2]),
                SurfaceTag::CapTop,
                SurfaceTag::CapBottom,
                SurfaceTag::CapSide,
            );
        }
    }
    Ok(m)
}

/// Meshes the die's body ([`Die::body_bounds_mm`]): the box die, or the
/// flat die's top face at z = 0 over a drawn slab.
pub fn mesh_die(die: &Die) -> TaggedMesh {
    let (lo, hi) = die.body_bounds_mm();
    box_mesh(
        lo,
        hi,
        SurfaceTag::DieTop,
        SurfaceTag::DieBottom,
        SurfaceTag::DieSide,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn shapes() -> Vec<Cap> {
        vec![
            Cap::new(
                CapShape::Cylinder {
                    radius_mm: 1.25,
                    height_mm: 0.25,
                },
                0.005,
            )
            .unwrap(),
            Cap::new(
                CapShape::Dome {
                    radius_mm: 1.25,
                    height_mm: 0.5,
                },
                0.005,
            )
            .unwrap(),
            Cap::new(
                CapShape::Dome {
                    radius_mm: 1.0,
                    height_mm: 1.0,
                },
                0.0,
            )
            .unwrap(),
            Cap::new(
                CapShape::Dome {
                    radius_mm: 1.0,
                    height_mm: 1.6,
                },
                0.0,
            )
            .unwrap(),
            Cap::new(
                CapShape::Box {
                    size_mm: [2.0, 1.5, 0.3],
                },
                0.01,
            )
            .unwrap(),
        ]
    }

    #[test]
    fn meshes_are_closed_and_outward() {
        for cap in shapes() {
            for res in [
                MeshResolution::new(3, 1).unwrap(),
                MeshResolution::new(64, 5).unwrap(),
            ] {
                let m = mesh_cap(&cap, res).unwrap();
                m.check_closed_oriented()
                    .unwrap_or_else(|e| panic!("{cap:?} {res:?}: {e}"));
            }
        }
        mesh_die(&Die::new([1.0, 1.0], None).unwrap())
            .check_closed_oriented()
            .unwrap();
    }

    #[test]
    fn cylinder_volume_and_areas_are_the_inscribed_polygon() {
        let (r, h, n) = (1.25, 0.25, 96u32);
        let cap = Cap::new(
            CapShape::Cylinder {
                radius_mm: r,
                height_mm: h,
            },
            0.005,
        )
        .unwrap();
        let m = mesh_cap(&cap, MeshResolution::new(n, 4).unwrap()).unwrap();
        let poly = n as f64 / 2.0 * r * r * (2.0 * PI / n as f64).sin();
        assert!((m.volume() - poly * h).abs() < 1e-13);
        let a = m.area_by_tag();
        let side = n as f64 * 2.0 * r * (PI / n as f64).sin() * h;
        assert_eq!(a.len(), 3);
        assert!(
            (a[0].1 - poly).abs() < 1e-12
                && (a[1].1 - side).abs() < 1e-12
                && (a[2].1 - poly).abs() < 1e-12
        );
    }

    /// Faceting error bound of an inscribed mesh: deficit ≤ A_curved · s,
    /// s = R (1 − cos δ) the largest sagitta of a facet whose angular
    /// half-diagonal is δ = √((α/2)² + (β/2)²), α = 2π/N, β = polar ring step.
    pub(crate) fn volume_deficit_bound(cap: &Cap, res: MeshResolution) -> f64 {
        let alpha = 2.0 * PI / res.segments as f64;
        match cap.shape {
            CapShape::Cylinder {
                radius_mm: r,
                height_mm: h,
            } => 2.0 * PI * r * h * r * (1.0 - (alpha / 2.0).cos()),
            CapShape::Dome { height_mm: h, .. } => {
                let (big_r, _) = cap.dome_sphere().unwrap();
                let theta_max = ((big_r - h) / big_r).acos();
                let beta = theta_max / res.rings as f64;
                let delta = ((alpha / 2.0).powi(2) + (beta / 2.0).powi(2)).sqrt();
                2.0 * PI * big_r * h * big_r * (1.0 - delta.cos())
            }
            CapShape::Box { .. } => 0.0,
            CapShape::Frustum {
                bottom_radius_mm: a,
                top_radius_mm: b,
                height_mm: h,
            } => {
                let (r, slant) = (a.max(b), (h * h + (b - a) * (b - a)).sqrt());
                PI * (a + b) * slant * r * (1.0 - (alpha / 2.0).cos())
            }
        }
    }

    #[test]
    fn faceting_error_of_the_volume_is_bounded_and_second_order() {
        for cap in shapes() {
            let mut prev: Option<f64> = None;
            for n in [32u32, 128, 512] {
                let res = MeshResolution::new(n, n / 4).unwrap();
                let m = mesh_cap(&cap, res).unwrap();
                let deficit = cap.volume_mm3() - m.volume();
                let bound = volume_deficit_bound(&cap, res);
                if bound == 0.0 {
                    assert!(deficit.abs() < 1e-14, "{cap:?}: box volume {deficit:e}");
                    continue;
                }
                assert!(
                    deficit > 0.0 && deficit <= bound,
                    "{cap:?} N={n}: deficit {deficit:e} bound {bound:e}"
                );
                // Second order: 4× the segments, 16× less error (±25 %).
                if let Some(p) = prev {
                    let ratio = p / deficit;
                    assert!(
                        (12.0..20.0).contains(&ratio),
                        "{cap:?} N={n}: convergence ratio {ratio}"
                    );
                }
                prev = Some(deficit);
            }
        }
    }

    #[test]
    fn defects_are_named() {
        let cap = shapes()[0];
        let good = mesh_cap(&cap, MeshResolution::new(8, 2).unwrap()).unwrap();
        let mut open = good.clone();
        open.triangles.pop();
        open.tags.pop();
        assert!(open
            .check_closed_oriented()
            .unwrap_err()
            .to_string()
            .contains("not closed"));
        let mut flipped = good.clone();
        flipped.triangles[3].swap(0, 1);
        assert!(flipped
            .check_closed_oriented()
            .unwrap_err()
            .to_string()
            .contains("inconsistent orientation"));
        let mut inward = good.clone();
        for t in &mut inward.triangles {
            t.swap(0, 1);
        }
        assert!(inward
            .check_closed_oriented()
            .unwrap_err()
            .to_string()
            .contains("inward"));
        let mut nan = good.clone();
        nan.vertices[2].y = f64::NAN;
        assert!(nan
            .check_closed_oriented()
            .unwrap_err()
            .to_string()
            .contains("not finite"));
        let mut dup = good.clone();
        dup.vertices.push(dup.vertices[0]);
        assert!(dup
            .check_closed_oriented()
            .unwrap_err()
            .to_string()
            .contains("duplicates"));
        assert!(TaggedMesh::default()
            .check_closed_oriented()
            .unwrap_err()
            .to_string()
            .contains("empty"));
    }
}
