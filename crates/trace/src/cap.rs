//! [`CapGeometry`]: the closed region of binder the transport moves photons
//! in and out of — either a [`geometry::Body`] (mesh or analytic, from the
//! geometry crate) or one of a few exact analytic shapes the transport owns
//! for validation and benchmarks (an infinite slab, a cylinder, unbounded
//! space).
//!
//! The transport always knows whether a photon is inside or outside the cap,
//! so it asks two different questions: [`CapGeometry::exit`] (nearest point
//! where a ray from inside leaves) and [`CapGeometry::entry`] (nearest point
//! where a ray from outside enters). For the analytic shapes these are
//! answered exactly from the side the photon is on, which makes them robust
//! for rays that start on the surface (after a reflection or refraction).

use geometry::{Body, CapShape, DVec3, Hit, Ray, SurfaceTag};

/// How close to z = 0 (mm) a cap bottom, or a point on it, counts as lying on
/// the floor plane of the die and the substrate.
pub const FLOOR_TOLERANCE_MM: f64 = 1e-9;

/// The cap as the transport sees it. All shapes are centred on the z axis.
#[derive(Debug, Clone)]
pub enum CapGeometry {
    /// A body from the geometry crate (a tagged mesh or an analytic shape).
    Body(Body),
    /// The infinite slab `z_bottom_mm ≤ z ≤ z_top_mm` (no side face).
    Slab { z_bottom_mm: f64, z_top_mm: f64 },
    /// A cylinder of radius `radius_mm` between two z planes.
    Cylinder {
        radius_mm: f64,
        z_bottom_mm: f64,
        z_top_mm: f64,
    },
    /// All of space is medium: photons never meet a boundary (benchmarks of
    /// the infinite-medium random walk). Photons start inside.
    Unbounded,
}

impl CapGeometry {
    /// Nearest point where a ray from *inside* the cap leaves it, with
    /// 0 < t ≤ t_max.
    ///
    /// Flights that end inside are answered without a surface test: every
    /// analytic cap is convex, so a segment whose both ends are inside stays
    /// inside (the start is inside by the caller's bookkeeping).
    #[inline(always)]
    pub fn exit(&self, origin: DVec3, dir: DVec3, t_max: f64) -> Option<Hit> {
        // The common case (most flights end inside), inlined into the
        // transport loop; the surface test stays out of line.
        if let CapGeometry::Cylinder {
            radius_mm,
            z_bottom_mm,
            z_top_mm,
        } = self
        {
            let end = origin + t_max * dir;
            if end.z < *z_top_mm
                && end.z > *z_bottom_mm
                && end.x * end.x + end.y * end.y < radius_mm * radius_mm
            {
                return None;
            }
        }
        self.exit_test(origin, dir, t_max)
    }

    #[inline(never)]
    fn exit_test(&self, origin: DVec3, dir: DVec3, t_max: f64) -> Option<Hit> {
        match self {
            CapGeometry::Body(b) => {
                if t_max.is_finite()
                    && b.as_analytic()
                        .is_some_and(|c| c.contains(origin + t_max * dir))
                {
                    return None;
                }
                body_hit(b, origin, dir, t_max)
            }
            CapGeometry::Slab {
                z_bottom_mm,
                z_top_mm,
            } => {
                let end_z = origin.z + t_max * dir.z;
                if end_z < *z_top_mm && end_z > *z_bottom_mm {
                    return None;
                }
                let (t, tag, nz) = if dir.z > 0.0 {
                    ((z_top_mm - origin.z) / dir.z, SurfaceTag::CapTop, 1.0)
                } else if dir.z < 0.0 {
                    (
                        (z_bottom_mm - origin.z) / dir.z,
                        SurfaceTag::CapBottom,
                        -1.0,
                    )
                } else {
                    return None;
                };
                let t = t.max(0.0);
                (t <= t_max).then(|| planar_hit(origin, dir, t, tag, nz))
            }
            CapGeometry::Cylinder {
                radius_mm,
                z_bottom_mm,
                z_top_mm,
            } => {
                // (A flight ending inside was answered by `exit`.)
                let mut best = f64::INFINITY;
                let mut tag = SurfaceTag::CapSide;
                if dir.z > 0.0 {
                    best = (z_top_mm - origin.z) / dir.z;
                    tag = SurfaceTag::CapTop;
                } else if dir.z < 0.0 {
                    best = (z_bottom_mm - origin.z) / dir.z;
                    tag = SurfaceTag::CapBottom;
                }
                // Leaving root of |o_xy + t d_xy|² = r².
                let a = dir.x * dir.x + dir.y * dir.y;
                if a > 0.0 {
                    let b = origin.x * dir.x + origin.y * dir.y;
                    let c = origin.x * origin.x + origin.y * origin.y - radius_mm * radius_mm;
                    let disc = (b * b - a * c).max(0.0);
                    let t_side = (-b + disc.sqrt()) / a;
                    if t_side < best {
                        best = t_side;
                        tag = SurfaceTag::CapSide;
                    }
                }
                let t = best.max(0.0);
                if t.is_nan() || t > t_max {
                    return None;
                }
                let p = origin + t * dir;
                let normal = match tag {
                    SurfaceTag::CapTop => DVec3::Z,
                    SurfaceTag::CapBottom => DVec3::NEG_Z,
                    _ => DVec3::new(p.x, p.y, 0.0).normalize_or(DVec3::X),
                };
                Some(Hit {
                    t,
                    point: p,
                    normal,
                    tag,
                })
            }
            CapGeometry::Unbounded => None,
        }
    }

    /// Nearest point where a ray from *outside* the cap enters it, with
    /// 0 < t ≤ t_max.
    #[inline]
    pub fn entry(&self, origin: DVec3, dir: DVec3, t_max: f64) -> Option<Hit> {
        match self {
            CapGeometry::Body(b) => body_hit(b, origin, dir, t_max),
            CapGeometry::Slab {
                z_bottom_mm,
                z_top_mm,
            } => {
                let (t, tag, nz) = if dir.z > 0.0 && origin.z <= *z_bottom_mm {
                    (
                        (z_bottom_mm - origin.z) / dir.z,
                        SurfaceTag::CapBottom,
                        -1.0,
                    )
                } else if dir.z < 0.0 && origin.z >= *z_top_mm {
                    ((z_top_mm - origin.z) / dir.z, SurfaceTag::CapTop, 1.0)
                } else {
                    return None;
                };
                (t > 0.0 && t <= t_max).then(|| planar_hit(origin, dir, t, tag, nz))
            }
            CapGeometry::Cylinder {
                radius_mm,
                z_bottom_mm,
                z_top_mm,
            } => {
                // Clip the ray against the three slabs of the convex cylinder:
                // the entry is the largest entering t, valid if below the
                // smallest leaving t.
                let mut t_in = 0.0f64;
                let mut t_out = t_max;
                let mut tag = None;
                if dir.z != 0.0 {
                    let ta = (z_bottom_mm - origin.z) / dir.z;
                    let tb = (z_top_mm - origin.z) / dir.z;
                    let (t0, t1, tag0) = if dir.z > 0.0 {
                        (ta, tb, SurfaceTag::CapBottom)
                    } else {
                        (tb, ta, SurfaceTag::CapTop)
                    };
                    if t0 > t_in {
                        t_in = t0;
                        tag = Some(tag0);
                    }
                    t_out = t_out.min(t1);
                } else if origin.z < *z_bottom_mm || origin.z > *z_top_mm {
                    return None;
                }
                let a = dir.x * dir.x + dir.y * dir.y;
                let c = origin.x * origin.x + origin.y * origin.y - radius_mm * radius_mm;
                if a > 0.0 {
                    let b = origin.x * dir.x + origin.y * dir.y;
                    let disc = b * b - a * c;
                    if disc <= 0.0 {
                        return None;
                    }
                    let sq = disc.sqrt();
                    let t0 = (-b - sq) / a;
                    let t1 = (-b + sq) / a;
                    if t0 > t_in {
                        t_in = t0;
                        tag = Some(SurfaceTag::CapSide);
                    }
                    t_out = t_out.min(t1);
                } else if c > 0.0 {
                    return None;
                }
                let tag = tag?;
                if !(t_in > 0.0 && t_in <= t_out) {
                    return None;
                }
                let p = origin + t_in * dir;
                let normal = match tag {
                    SurfaceTag::CapTop => DVec3::Z,
                    SurfaceTag::CapBottom => DVec3::NEG_Z,
                    _ => DVec3::new(p.x, p.y, 0.0).normalize_or(DVec3::X),
                };
                Some(Hit {
                    t: t_in,
                    point: p,
                    normal,
                    tag,
                })
            }
            CapGeometry::Unbounded => None,
        }
    }

    /// The transport's view of a geometry body: an analytic cylinder becomes
    /// the exact [`CapGeometry::Cylinder`] (the same surface and tags, with the
    /// fast inside test); every other body is used as it is.
    pub fn from_body(body: Body) -> Self {
        if let Some(cap) = body.as_analytic() {
            if let CapShape::Cylinder {
                radius_mm,
                height_mm,
            } = cap.shape
            {
                return CapGeometry::Cylinder {
                    radius_mm,
                    z_bottom_mm: cap.gap_mm,
                    z_top_mm: cap.gap_mm + height_mm,
                };
            }
        }
        CapGeometry::Body(body)
    }

    /// The origin of a ray restarted at surface point `p` (normal `n`) in
    /// direction `dir`: analytic shapes answer from the side the photon is
    /// on and need no offset; a mesh body gets the point moved off the
    /// surface, so the ray does not hit the face it starts on.
    #[inline]
    pub fn restart_origin(&self, p: DVec3, n: DVec3, dir: DVec3) -> DVec3 {
        match self {
            CapGeometry::Body(_) => geometry::offset_ray_origin(p, n, dir),
            _ => p,
        }
    }

    /// Whether `p` is inside the cap (boundary included).
    pub fn contains(&self, p: DVec3) -> bool {
        match self {
            CapGeometry::Body(b) => b.contains(p),
            CapGeometry::Slab {
                z_bottom_mm,
                z_top_mm,
            } => p.z >= *z_bottom_mm && p.z <= *z_top_mm,
            CapGeometry::Cylinder {
                radius_mm,
                z_bottom_mm,
                z_top_mm,
            } => {
                p.z >= *z_bottom_mm
                    && p.z <= *z_top_mm
                    && p.x * p.x + p.y * p.y <= radius_mm * radius_mm
            }
            CapGeometry::Unbounded => true,
        }
    }

    /// Whether the cap's bottom lies on the plane z = 0 of the die and the
    /// substrate (a gap of 0): there the binder touches them directly.
    pub fn sits_on_floor(&self) -> bool {
        match self {
            CapGeometry::Body(b) => b.bounds().0.z.abs() <= FLOOR_TOLERANCE_MM,
            CapGeometry::Slab { z_bottom_mm, .. } | CapGeometry::Cylinder { z_bottom_mm, .. } => {
                z_bottom_mm.abs() <= FLOOR_TOLERANCE_MM
            }
            CapGeometry::Unbounded => false,
        }
    }

    /// Whether photons start inside the cap (only [`CapGeometry::Unbounded`]).
    pub fn is_unbounded(&self) -> bool {
        matches!(self, CapGeometry::Unbounded)
    }

    /// Checks the analytic shapes' dimensions.
    pub fn validate(&self) -> Result<(), String> {
        match self {
            CapGeometry::Body(_) | CapGeometry::Unbounded => Ok(()),
            CapGeometry::Slab {
                z_bottom_mm,
                z_top_mm,
            } => {
                if z_bottom_mm.is_finite()
                    && z_top_mm.is_finite()
                    && *z_bottom_mm >= 0.0
                    && z_top_mm > z_bottom_mm
                {
                    Ok(())
                } else {
                    Err(format!(
                        "slab cap needs 0 ≤ z_bottom_mm < z_top_mm (got {z_bottom_mm}, {z_top_mm})"
                    ))
                }
            }
            CapGeometry::Cylinder {
                radius_mm,
                z_bottom_mm,
                z_top_mm,
            } => {
                if radius_mm.is_finite()
                    && *radius_mm > 0.0
                    && z_bottom_mm.is_finite()
                    && z_top_mm.is_finite()
                    && *z_bottom_mm >= 0.0
                    && z_top_mm > z_bottom_mm
                {
                    Ok(())
                } else {
                    Err(format!(
                        "cylinder cap needs radius_mm > 0 and 0 ≤ z_bottom_mm < z_top_mm (got {radius_mm}, {z_bottom_mm}, {z_top_mm})"
                    ))
                }
            }
        }
    }
}

#[inline]
fn planar_hit(origin: DVec3, dir: DVec3, t: f64, tag: SurfaceTag, nz: f64) -> Hit {
    Hit {
        t,
        point: origin + t * dir,
        normal: DVec3::new(0.0, 0.0, nz),
        tag,
    }
}

#[inline]
fn body_hit(b: &Body, origin: DVec3, dir: DVec3, t_max: f64) -> Option<Hit> {
    let ray = Ray { origin, dir };
    b.intersect(&ray, t_max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cylinder_entry_and_exit() {
        let c = CapGeometry::Cylinder {
            radius_mm: 1.0,
            z_bottom_mm: 0.1,
            z_top_mm: 0.3,
        };
        // From below, straight up: enters the bottom at t = 0.1, leaves the top at 0.2 more.
        let h = c.entry(DVec3::ZERO, DVec3::Z, 10.0).unwrap();
        assert!((h.t - 0.1).abs() < 1e-15 && h.tag == SurfaceTag::CapBottom);
        let h2 = c.exit(h.point, DVec3::Z, 10.0).unwrap();
        assert!((h2.t - 0.2).abs() < 1e-15 && h2.tag == SurfaceTag::CapTop);
        // Horizontal from inside: leaves the side at r = 1.
        let h3 = c.exit(DVec3::new(0.5, 0.0, 0.2), DVec3::X, 10.0).unwrap();
        assert!((h3.t - 0.5).abs() < 1e-12 && h3.tag == SurfaceTag::CapSide);
        assert!((h3.normal - DVec3::X).length() < 1e-12);
        // From outside the side, horizontal: enters at x = -1.
        let h4 = c.entry(DVec3::new(-3.0, 0.0, 0.2), DVec3::X, 10.0).unwrap();
        assert!((h4.t - 2.0).abs() < 1e-12 && h4.tag == SurfaceTag::CapSide);
        // Misses: passes above, or below going down.
        assert!(c
            .entry(DVec3::new(-3.0, 0.0, 0.5), DVec3::X, 10.0)
            .is_none());
        assert!(c
            .entry(DVec3::new(0.0, 0.0, 0.05), DVec3::NEG_Z, 10.0)
            .is_none());
        // Beyond t_max.
        assert!(c.entry(DVec3::ZERO, DVec3::Z, 0.05).is_none());
        // Oblique from the gap outside the radius, going up and in: enters the side.
        let d = DVec3::new(-1.0, 0.0, 1.0).normalize();
        let h5 = c.entry(DVec3::new(1.05, 0.0, 0.08), d, 10.0).unwrap();
        assert_eq!(h5.tag, SurfaceTag::CapSide);
        assert!((h5.point.x - 1.0).abs() < 1e-12);
    }

    #[test]
    fn slab_entry_and_exit() {
        let s = CapGeometry::Slab {
            z_bottom_mm: 0.01,
            z_top_mm: 0.21,
        };
        let d = DVec3::new(0.6, 0.0, 0.8);
        let h = s.entry(DVec3::ZERO, d, 1.0).unwrap();
        assert!((h.t - 0.0125).abs() < 1e-15);
        let h2 = s.exit(h.point, d, 1.0).unwrap();
        assert!((h2.t - 0.25).abs() < 1e-12 && h2.tag == SurfaceTag::CapTop);
        let h3 = s.exit(h2.point, DVec3::new(0.6, 0.0, -0.8), 1.0).unwrap();
        assert_eq!(h3.tag, SurfaceTag::CapBottom);
        assert!(s.entry(DVec3::new(0.0, 0.0, 0.3), DVec3::Z, 1.0).is_none());
    }
}
