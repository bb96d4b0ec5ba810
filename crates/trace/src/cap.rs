//! [`CapGeometry`]: the closed region of binder the transport moves photons
//! in and out of — either a [`geometry::Body`] (mesh or analytic, from the
//! geometry crate), the geometry crate's side-aware [`geometry::Cylinder`],
//! or one of two shapes the transport owns for validation and benchmarks
//! (an infinite slab, unbounded space).
//!
//! The transport always knows whether a photon is inside or outside the cap,
//! so it asks two different questions: [`CapGeometry::exit`] (nearest point
//! where a ray from inside leaves) and [`CapGeometry::entry`] (nearest point
//! where a ray from outside enters). For the analytic shapes these are
//! answered exactly from the side the photon is on, which makes them robust
//! for rays that start on the surface (after a reflection or refraction).

use geometry::{Body, Cylinder, DVec3, Hit, Ray, SurfaceTag};

/// How close to z = 0 (mm) a cap bottom, or a point on it, counts as lying on
/// the floor plane of the die and the substrate.
pub const FLOOR_TOLERANCE_MM: f64 = 1e-9;

/// The cap as the transport sees it. All shapes are centred on the z axis.
#[derive(Debug, Clone)]
pub enum CapGeometry {
    /// A body from the geometry crate (a tagged mesh or an analytic shape).
    Body(Body),
    /// The infinite slab `z_bottom_mm ≤ z ≤ z_top_mm` (no side face).
    Slab {
        /// Bottom plane, mm.
        z_bottom_mm: f64,
        /// Top plane, mm; > `z_bottom_mm`.
        z_top_mm: f64,
    },
    /// A cylinder of radius `radius_mm` between two z planes.
    Cylinder {
        /// Radius about the z axis, mm.
        radius_mm: f64,
        /// Bottom plane, mm.
        z_bottom_mm: f64,
        /// Top plane, mm; > `z_bottom_mm`.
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
        match self {
            // The common case, with its inside test inlined into the walk.
            CapGeometry::Cylinder { .. } => self.cylinder()?.exit(origin, dir, t_max),
            _ => self.exit_test(origin, dir, t_max),
        }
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
            CapGeometry::Cylinder { .. } => self.cylinder()?.exit(origin, dir, t_max),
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
            CapGeometry::Cylinder { .. } => self.cylinder()?.entry(origin, dir, t_max),
            CapGeometry::Unbounded => None,
        }
    }

    /// For [`CapGeometry::Cylinder`], the geometry crate's cylinder, which
    /// traces it.
    #[inline(always)]
    fn cylinder(&self) -> Option<Cylinder> {
        match *self {
            CapGeometry::Cylinder {
                radius_mm,
                z_bottom_mm,
                z_top_mm,
            } => Some(Cylinder {
                radius_mm,
                z_bottom_mm,
                z_top_mm,
            }),
            _ => None,
        }
    }

    /// The exact analytic cap behind this geometry, placed: an analytic
    /// body's cap, or the cylinder as a [`geometry::Cap`]; None for a mesh,
    /// the slab and unbounded space.
    pub fn exact_cap(&self) -> Option<geometry::Cap> {
        match self {
            CapGeometry::Body(b) => b.as_analytic().copied(),
            CapGeometry::Cylinder {
                radius_mm,
                z_bottom_mm,
                z_top_mm,
            } => Some(geometry::Cap {
                shape: geometry::CapShape::Cylinder {
                    radius_mm: *radius_mm,
                    height_mm: z_top_mm - z_bottom_mm,
                },
                gap_mm: *z_bottom_mm,
            }),
            CapGeometry::Slab { .. } | CapGeometry::Unbounded => None,
        }
    }

    /// The lowest z of the cap, mm (−∞ for unbounded space).
    pub fn bottom_z_mm(&self) -> f64 {
        match self {
            CapGeometry::Body(b) => b.bounds().0.z,
            CapGeometry::Slab { z_bottom_mm, .. } | CapGeometry::Cylinder { z_bottom_mm, .. } => {
                *z_bottom_mm
            }
            CapGeometry::Unbounded => f64::NEG_INFINITY,
        }
    }

    /// The transport's view of a geometry body: an analytic cylinder becomes
    /// the exact [`CapGeometry::Cylinder`] (the same surface and tags, with the
    /// fast inside test); every other body is used as it is.
    pub fn from_body(body: Body) -> Self {
        match body.as_analytic().and_then(|cap| cap.cylinder()) {
            Some(c) => CapGeometry::Cylinder {
                radius_mm: c.radius_mm,
                z_bottom_mm: c.z_bottom_mm,
                z_top_mm: c.z_top_mm,
            },
            None => CapGeometry::Body(body),
        }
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
            CapGeometry::Cylinder { .. } => self.cylinder().is_some_and(|c| c.contains(p)),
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
                if z_range_ok(*z_bottom_mm, *z_top_mm) {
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
                if radius_mm.is_finite() && *radius_mm > 0.0 && z_range_ok(*z_bottom_mm, *z_top_mm)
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

/// 0 ≤ z_bottom < z_top, both finite.
fn z_range_ok(z_bottom_mm: f64, z_top_mm: f64) -> bool {
    z_bottom_mm.is_finite() && z_top_mm.is_finite() && z_bottom_mm >= 0.0 && z_top_mm > z_bottom_mm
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
