//! The cone of the `frustum` cap and of the reflector cup's wall: one
//! surface, ρ = r₀ + k (z − z₀) about the z axis (k = (r₁ − r₀)/h), used by
//! [`crate::Cap`]'s `frustum` (convex: the solid cone ∩ the slab
//! g ≤ z ≤ g + h) and by [`Cup`], whose interior is that same frustum at
//! gap 0 (a photon in the air of the cup leaves it through the wall, the
//! floor or the opening: [`Cup::exit`]).
//!
//! Along a line o + t d the cone is the quadric
//! f(t) = |o_xy + t d_xy|² − (a + b t)² = A t² + 2 B t + C with
//! a = r₀ + k (o_z − z₀), b = k d_z; the solid cone (one nappe) is f ≤ 0
//! with a + b t ≥ 0. A > 0 (a line shallower than the cone): one interval
//! between the roots. A < 0 (steeper): both ends of the line are inside the
//! double cone, one in each nappe; the nappe of the frustum is the end
//! where a + b t grows (b > 0: [t₁, ∞), b < 0: (−∞, t₀]). The roots are
//! taken in the cancellation-free pair q/A, C/q (Press et al., *Numerical
//! Recipes* §5.6). The wrong nappe lies beyond the apex, outside every
//! slab in which r > 0, so clipping by the slab leaves the frustum.

use std::sync::Arc;

use glam::DVec3;

use crate::bvh::Bvh;
use crate::mesh::TaggedMesh;
use crate::shape::{Cap, CapShape};
use crate::{exit_tolerance, offset_ray_origin, GeometryError, SurfaceTag};

/// The parameter interval in which the line `o + t d` lies in the solid
/// cone ρ ≤ r₀ + k (z − z₀) (±∞ where it is unbounded), or None.
pub(crate) fn cone_interval(o: DVec3, d: DVec3, r0: f64, z0: f64, k: f64) -> Option<(f64, f64)> {
    let a = r0 + k * (o.z - z0);
    let b = k * d.z;
    let qa = d.x * d.x + d.y * d.y - b * b;
    let qb = o.x * d.x + o.y * d.y - a * b;
    let qc = o.x * o.x + o.y * o.y - a * a;
    if qa == 0.0 {
        // Parallel to a generator: f is linear.
        if qb == 0.0 {
            return (qc <= 0.0).then_some((f64::NEG_INFINITY, f64::INFINITY));
        }
        let t = -qc / (2.0 * qb);
        return Some(if qb > 0.0 {
            (f64::NEG_INFINITY, t)
        } else {
            (t, f64::INFINITY)
        });
    }
    let disc = qb * qb - qa * qc;
    if qa > 0.0 && disc < 0.0 {
        return None;
    }
    let s = disc.max(0.0).sqrt();
    let q = -(qb + s.copysign(qb));
    let (t0, t1) = if q == 0.0 {
        (0.0, 0.0)
    } else {
        let (x, y) = (q / qa, qc / q);
        if x <= y {
            (x, y)
        } else {
            (y, x)
        }
    };
    if qa > 0.0 {
        // The interval must be on the frustum's nappe.
        (a + b * 0.5 * (t0 + t1) >= 0.0).then_some((t0, t1))
    } else if b > 0.0 {
        Some((t1, f64::INFINITY))
    } else {
        Some((f64::NEG_INFINITY, t0))
    }
}

/// The point of the cone (r₀ at z₀, slope k) nearest `p` in its meridian
/// half-plane, z kept in [z_lo, z_hi], with the outward unit normal
/// (ρ̂ − k ẑ)/√(1 + k²) there.
pub(crate) fn cone_surface_point(
    p: DVec3,
    r0: f64,
    z0: f64,
    k: f64,
    z_lo: f64,
    z_hi: f64,
) -> (DVec3, DVec3) {
    let rho = (p.x * p.x + p.y * p.y).sqrt();
    let (ux, uy) = if rho > 0.0 {
        (p.x / rho, p.y / rho)
    } else {
        (1.0, 0.0)
    };
    // Project (ρ, z) onto the generator through (r₀, z₀) along (k, 1).
    let inv = 1.0 / (1.0 + k * k);
    let s = ((rho - r0) * k + (p.z - z0)) * inv;
    let z = (z0 + s).clamp(z_lo, z_hi);
    let r = r0 + k * (z - z0);
    let m = inv.sqrt();
    (
        DVec3::new(ux * r, uy * r, z),
        DVec3::new(ux * m, uy * m, -k * m),
    )
}

impl Cap {
    /// For a frustum: (r₀, z₀ = gap, slope k, z_top). None for other shapes.
    pub fn frustum_cone(&self) -> Option<(f64, f64, f64, f64)> {
        match self.shape {
            CapShape::Frustum {
                bottom_radius_mm: a,
                top_radius_mm: b,
                height_mm: h,
            } => Some((a, self.gap_mm, (b - a) / h, self.gap_mm + h)),
            _ => None,
        }
    }
}

/// The reflector cup: a conical wall about the z axis from radius
/// `bottom_radius_mm` at z = 0 to `top_radius_mm` at z = `height_mm`,
/// standing on the floor z = 0 (the die and the substrate), open at the top.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cup {
    /// Radius of the wall at the floor, mm.
    pub bottom_radius_mm: f64,
    /// Radius of the wall at its rim, mm.
    pub top_radius_mm: f64,
    /// Height of the rim above the floor, mm.
    pub height_mm: f64,
}

/// Relative slack of "lies on the wall" and "inside the cup": rounding of
/// the same length written twice.
pub const CUP_FIT_TOLERANCE: f64 = 1e-9;

/// Where a ray from inside the cup's air leaves it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CupExit {
    /// Hits the wall at this hit (normal out of the cup).
    Wall(crate::Hit),
    /// Reaches the floor z = 0 at distance t.
    Floor(f64),
    /// Leaves through the open top (never to come back).
    Opening,
}

impl Cup {
    /// A validated cup (`reflector.*` keys): positive finite lengths.
    pub fn new(
        bottom_radius_mm: f64,
        top_radius_mm: f64,
        height_mm: f64,
    ) -> Result<Cup, GeometryError> {
        for (k, v) in [
            ("reflector.bottom_radius_mm", bottom_radius_mm),
            ("reflector.top_radius_mm", top_radius_mm),
            ("reflector.height_mm", height_mm),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(GeometryError::InvalidShape(format!(
                    "{k} must be a positive finite length in mm, got {v}"
                )));
            }
        }
        Ok(Cup {
            bottom_radius_mm,
            top_radius_mm,
            height_mm,
        })
    }

    /// The wall's slope dρ/dz.
    pub fn slope(&self) -> f64 {
        (self.top_radius_mm - self.bottom_radius_mm) / self.height_mm
    }

    /// The wall's radius at height z, mm.
    pub fn radius_at(&self, z_mm: f64) -> f64 {
        // Exact at both ends (the rim's radius is the key's value).
        let s = z_mm / self.height_mm;
        self.bottom_radius_mm * (1.0 - s) + self.top_radius_mm * s
    }

    /// The inside of the cup as a body: the frustum of the wall at gap 0.
    pub fn interior(&self) -> Cap {
        Cap {
            shape: CapShape::Frustum {
                bottom_radius_mm: self.bottom_radius_mm,
                top_radius_mm: self.top_radius_mm,
                height_mm: self.height_mm,
            },
            gap_mm: 0.0,
        }
    }

    /// Checks that a die of footprint `size_mm` (centred on the axis) fits
    /// on the cup's floor: its corners within the wall's foot.
    pub fn check_die(&self, size_mm: [f64; 2]) -> Result<(), GeometryError> {
        let half_diagonal = 0.5 * (size_mm[0] * size_mm[0] + size_mm[1] * size_mm[1]).sqrt();
        if half_diagonal > self.bottom_radius_mm * (1.0 + CUP_FIT_TOLERANCE) {
            return Err(GeometryError::InvalidShape(format!(
                "reflector.bottom_radius_mm = {} is narrower than the die (die.size_mm = [{}, {}] \
                 reaches {half_diagonal} mm from the axis at its corners): give \
                 reflector.bottom_radius_mm ≥ {half_diagonal} or a smaller die",
                self.bottom_radius_mm, size_mm[0], size_mm[1]
            )));
        }
        Ok(())
    }

    /// Checks that `cap` stands inside the cup (its top at most at the rim,
    /// nowhere outside the wall) and tells whether its side lies on the wall
    /// (a `frustum` at gap 0 on the wall's cone: the binder fills the cup
    /// there and meets the wall with no air film). The error names the key
    /// and the fix.
    pub fn check_cap(&self, cap: &Cap) -> Result<bool, GeometryError> {
        let tol = CUP_FIT_TOLERANCE * self.top_radius_mm.max(self.bottom_radius_mm);
        let bad = |m: String| Err(GeometryError::InvalidShape(m));
        let (lo, hi) = cap.bounds();
        if hi.z > self.height_mm + tol {
            return bad(format!(
                "the cap reaches z = {} mm, above the reflector's rim (reflector.height_mm = {}): \
                 lower the cap or raise the rim",
                hi.z, self.height_mm
            ));
        }
        // The cap's widest radius at its bottom and top planes (a convex
        // body about the axis whose widest point is on one of them, or a
        // dome / box, bounded by their extents).
        let (r_bottom, r_top) = match cap.shape {
            CapShape::Frustum {
                bottom_radius_mm,
                top_radius_mm,
                ..
            } => (bottom_radius_mm, top_radius_mm),
            CapShape::Cylinder { radius_mm, .. } => (radius_mm, radius_mm),
            CapShape::Box { size_mm: s } => {
                let r = (0.25 * (s[0] * s[0] + s[1] * s[1])).sqrt();
                (r, r)
            }
            CapShape::Dome { .. } => {
                let e = cap.top_half_extent_mm()[0];
                (e, e)
            }
        };
        let (w_bottom, w_top) = (self.radius_at(lo.z), self.radius_at(hi.z));
        if r_bottom > w_bottom + tol || r_top > w_top + tol {
            return bad(format!(
                "the cap (radius {r_bottom} mm at z = {} mm, {r_top} mm at z = {} mm) crosses the reflector wall \
                 (radius {w_bottom} mm and {w_top} mm there): make the cap narrower or the cup wider",
                lo.z, hi.z
            ));
        }
        let on_floor = lo.z.abs() <= tol;
        let fills_bottom = (r_bottom - w_bottom).abs() <= tol;
        if let CapShape::Frustum { top_radius_mm, .. } = cap.shape {
            if on_floor && fills_bottom {
                if (top_radius_mm - w_top).abs() > tol {
                    return bad(format!(
                        "cap.top_radius_mm = {top_radius_mm}: a frustum that fills the cup (its bottom on the \
                         wall's foot) must follow the wall: give cap.top_radius_mm = {w_top} (the wall's radius \
                         at cap.height_mm)"
                    ));
                }
                return Ok(true);
            }
        }
        Ok(false)
    }

    /// Where a ray from a point inside the cup (in its air) leaves it:
    /// through the wall, the floor or the opening.
    pub fn exit(&self, origin: DVec3, dir: DVec3) -> CupExit {
        let inside = self.interior();
        let Some(iv) = inside.interval(origin, dir) else {
            // Grazing the boundary: out through the top or down to the floor.
            return if dir.z < 0.0 {
                CupExit::Floor(-origin.z / dir.z)
            } else {
                CupExit::Opening
            };
        };
        let t = iv.t_out.max(0.0);
        match iv.tag_out {
            SurfaceTag::CapSide => {
                let (point, normal) = inside.surface_point(origin + t * dir, iv.face_out);
                CupExit::Wall(crate::Hit {
                    t,
                    point,
                    normal,
                    tag: SurfaceTag::CapSide,
                })
            }
            SurfaceTag::CapBottom => CupExit::Floor(t),
            _ => CupExit::Opening,
        }
    }
}

/// The reflector wall as the transport traces it: the exact cone of a
/// [`Cup`], or the triangles of its mesh (the `reflector_wall` faces of a
/// scene PLY's body 2, see [`crate::mesh_cup`]) in a [`Bvh`]. Both answer
/// [`CupWall::exit`] as [`Cup::exit`] does; the floor is the plane z = 0
/// in both (the mesh's floor lies on it exactly).
#[derive(Debug, Clone)]
pub enum CupWall {
    /// The exact cone.
    Cone(Cup),
    /// The wall's triangles, for the cup they render.
    Mesh(Arc<MeshWall>),
}

/// The triangles of a cup's wall in a BVH, wound with their normals out of
/// the cup (see [`CupWall`]).
#[derive(Debug)]
pub struct MeshWall {
    cup: Cup,
    bvh: Bvh,
}

impl CupWall {
    /// The wall of `cup` traced from the `reflector_wall` faces of
    /// `cup_mesh` (faces pointing into the cup, as a scene PLY holds them;
    /// other faces, the floor, are left out). The caller checks that the
    /// mesh renders `cup` (`geometry::ply::check_mesh_fits_cup`).
    pub fn from_mesh(cup: Cup, cup_mesh: &TaggedMesh) -> Result<CupWall, GeometryError> {
        let mut wall = cup_mesh.filter_tags(|t| t == SurfaceTag::ReflectorWall);
        if wall.triangles.is_empty() {
            return Err(GeometryError::InvalidMesh(
                "the cup mesh has no `reflector_wall` faces".into(),
            ));
        }
        // Normals out of the cup, as `Cup::exit` gives them.
        for t in &mut wall.triangles {
            t.swap(1, 2);
        }
        let bvh = Bvh::build(&wall.vertices, &wall.triangles, &wall.tags);
        Ok(CupWall::Mesh(Arc::new(MeshWall { cup, bvh })))
    }

    /// The cup this wall is (or renders).
    pub fn cup(&self) -> &Cup {
        match self {
            CupWall::Cone(c) => c,
            CupWall::Mesh(m) => &m.cup,
        }
    }

    /// Number of wall triangles (0 for the exact cone).
    pub fn triangle_count(&self) -> usize {
        match self {
            CupWall::Cone(_) => 0,
            CupWall::Mesh(m) => m.bvh.triangle_count(),
        }
    }

    /// Where a ray from a point inside the cup (in its air) leaves it:
    /// through the wall, the floor or the opening (as [`Cup::exit`]).
    ///
    /// A mesh wall's hit point is moved off the facet into the cup
    /// ([`offset_ray_origin`]): the walk restarts the bounced ray from it,
    /// and every bounced direction points into the cup, so the ray never
    /// meets the facet it left. Its tag is `ReflectorWall` (the cone's is
    /// the interior frustum's `CapSide`).
    #[inline]
    pub fn exit(&self, origin: DVec3, dir: DVec3) -> CupExit {
        match self {
            CupWall::Cone(c) => c.exit(origin, dir),
            CupWall::Mesh(m) => {
                let t_floor = if dir.z < 0.0 {
                    -origin.z / dir.z
                } else {
                    f64::INFINITY
                };
                match m
                    .bvh
                    .intersect(origin, dir, t_floor, exit_tolerance(origin))
                {
                    Some(h) => CupExit::Wall(crate::Hit {
                        t: h.t,
                        point: offset_ray_origin(h.point, h.normal, -h.normal),
                        normal: h.normal,
                        tag: h.tag,
                    }),
                    None if dir.z < 0.0 => CupExit::Floor(t_floor.max(0.0)),
                    None => CupExit::Opening,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh_cup;

    /// Rays from inside the cup: the mesh wall of many segments answers as
    /// the cone (same kind of exit, the distance and normal within the
    /// faceting), and a bounced ray restarted from its hit point leaves the
    /// facet behind.
    #[test]
    fn the_mesh_wall_exits_as_the_cone() {
        let cup = Cup::new(1.25, 1.6, 0.4).unwrap();
        let n = 4096;
        let wall = CupWall::from_mesh(cup, &mesh_cup(&cup, Some([1.0, 1.0]), n).unwrap()).unwrap();
        assert_eq!(wall.triangle_count(), 2 * n as usize);
        let sag = 1.6 * (1.0 - (std::f64::consts::PI / n as f64).cos());
        let mut s = 0x2545_f491_4f6c_dd1du64;
        let mut u = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut walls, mut floors, mut openings, mut grazing) = (0, 0, 0, 0);
        for _ in 0..4000 {
            let o = DVec3::new(1.6 * u() - 0.8, 1.6 * u() - 0.8, 0.39 * u() + 0.005);
            let ct = 2.0 * u() - 1.0;
            let ph = std::f64::consts::TAU * u();
            let st = (1.0 - ct * ct).sqrt();
            let d = DVec3::new(st * ph.cos(), st * ph.sin(), ct);
            match (cup.exit(o, d), wall.exit(o, d)) {
                (CupExit::Wall(a), CupExit::Wall(b)) => {
                    walls += 1;
                    assert!((a.t - b.t).abs() < 100.0 * sag / d.dot(a.normal).max(1e-3));
                    assert!(a.normal.dot(b.normal) > (2.0 * std::f64::consts::PI / n as f64).cos());
                    assert!(b.normal.dot(d) > 0.0);
                    let r = d - b.normal * (2.0 * d.dot(b.normal));
                    match wall.exit(b.point, r) {
                        CupExit::Wall(h) => assert!(h.t > 1e-6, "re-hit at {}", h.t),
                        CupExit::Floor(t) => assert!(t > 0.0),
                        CupExit::Opening => {}
                    }
                }
                (CupExit::Floor(a), CupExit::Floor(b)) => {
                    floors += 1;
                    assert_eq!(a, b);
                }
                (CupExit::Opening, CupExit::Opening) => openings += 1,
                // A ray through the sliver between the facets and the
                // cone: it crosses the floor or the rim plane between the
                // polygon's inradius and the circle.
                (a, b) => {
                    let down = matches!((a, b), (CupExit::Floor(_), _) | (_, CupExit::Floor(_)));
                    let (z, r) = if down { (0.0, 1.25) } else { (0.4, 1.6) };
                    let p = o + d * ((z - o.z) / d.z);
                    let rho = (p.x * p.x + p.y * p.y).sqrt();
                    let inradius = r * (std::f64::consts::PI / n as f64).cos();
                    assert!(
                        rho > inradius - 1e-9 && rho < r + 1e-9,
                        "{a:?} vs {b:?}: ρ {rho}"
                    );
                    grazing += 1;
                }
            }
        }
        assert!(
            walls > 500 && floors > 1000 && openings > 1000 && grazing < 20,
            "{walls} {floors} {openings} {grazing}"
        );
    }
}
