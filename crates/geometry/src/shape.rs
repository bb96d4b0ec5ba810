//! Analytic shapes of docs/reference.md: the cap (`cylinder`, `dome`, `box`) placed with
//! its base at z = gap on the z axis, the die (a box whose top face is z = 0),
//! and exact ray intersection of the cap shapes.
//!
//! Every cap shape is **convex**: the intersection of a few convex sets
//! (cylinder = infinite circular cylinder ∩ slab g ≤ z ≤ g + h; dome = ball ∩
//! half-space z ≥ g; box = three slabs). A line meets a convex body in one
//! interval [t_in, t_out]; [`Cap::interval`] computes it as the intersection of
//! the intervals of the constituent sets (Kay–Kajiya slabs; quadratics solved
//! in the cancellation-free form of Haines et al., *Ray Tracing Gems* ch. 7,
//! with the root pair q/a, c/q of Press et al., *Numerical Recipes* §5.6). No
//! epsilon is involved: edges and corners are where two intervals meet, so a
//! ray aimed at an edge returns one of the two faces, never neither.
//!
//! # Dome
//! A spherical cap given by its base radius a and apex height h: sphere
//! radius R = (a² + h²) / (2h), centre z_c = g + h − R. h = a is a
//! hemisphere; h < a a flatter cap; h > a (more than a hemisphere) is
//! supported too: the body is still ball ∩ half-space, so still convex, and
//! its widest radius is then R > a. The curved surface is tagged `CapTop`
//! (a dome has no side), its flat base `CapBottom`.

use glam::DVec3;

use crate::{GeometryError, SurfaceTag};

// The die lives in its own module; these names stay where they were.
pub use crate::die::{floor_hit, Die};

/// The cap's shape, centred on the z axis (docs/reference.md).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CapShape {
    /// Circular cylinder of radius r and height h.
    Cylinder {
        /// Radius r, mm.
        radius_mm: f64,
        /// Height h, mm.
        height_mm: f64,
    },
    /// Spherical cap of base radius a and apex height h (see the module doc).
    Dome {
        /// Base radius a, mm.
        radius_mm: f64,
        /// Apex height h above the base, mm.
        height_mm: f64,
    },
    /// Rectangular box of size [x, y, z].
    Box {
        /// Edge lengths [x, y, z], mm.
        size_mm: [f64; 3],
    },
    /// Frustum of a cone: radius r₀ at its base, r₁ at its top, height h
    /// (the binder filling a reflector cup; [`crate::cone`]).
    Frustum {
        /// Base radius r₀, mm.
        bottom_radius_mm: f64,
        /// Top radius r₁, mm.
        top_radius_mm: f64,
        /// Height h, mm.
        height_mm: f64,
    },
}

/// A placed cap: `shape` with its base at z = `gap_mm`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cap {
    /// The cap's shape, centred on the z axis.
    pub shape: CapShape,
    /// Height of the cap's base above the die top, mm; ≥ 0.
    pub gap_mm: f64,
}

pub(crate) fn check_len(name: &str, v: f64) -> Result<(), GeometryError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(GeometryError::InvalidShape(format!(
            "{name} must be a positive finite length in mm, got {v}"
        )))
    }
}

impl Cap {
    /// Validates sizes (positive, finite) and the gap (finite, ≥ 0).
    pub fn new(shape: CapShape, gap_mm: f64) -> Result<Cap, GeometryError> {
        match shape {
            CapShape::Cylinder {
                radius_mm,
                height_mm,
            } => {
                check_len("cap.radius_mm", radius_mm)?;
                check_len("cap.height_mm", height_mm)?;
            }
            CapShape::Dome {
                radius_mm,
                height_mm,
            } => {
                check_len("cap.radius_mm", radius_mm)?;
                check_len("cap.height_mm", height_mm)?;
            }
            CapShape::Box { size_mm } => {
                for (i, v) in size_mm.iter().enumerate() {
                    check_len(&format!("cap.size_mm[{i}]"), *v)?;
                }
            }
            CapShape::Frustum {
                bottom_radius_mm,
                top_radius_mm,
                height_mm,
            } => {
                check_len("cap.bottom_radius_mm", bottom_radius_mm)?;
                check_len("cap.top_radius_mm", top_radius_mm)?;
                check_len("cap.height_mm", height_mm)?;
            }
        }
        if !(gap_mm.is_finite() && gap_mm >= 0.0) {
            return Err(GeometryError::InvalidShape(format!(
                "cap.gap_mm must be a finite length ≥ 0 mm, got {gap_mm}"
            )));
        }
        Ok(Cap { shape, gap_mm })
    }

    /// For a dome: (sphere radius R, centre z). None for other shapes.
    pub fn dome_sphere(&self) -> Option<(f64, f64)> {
        match self.shape {
            CapShape::Dome {
                radius_mm: a,
                height_mm: h,
            } => {
                let r = (a * a + h * h) / (2.0 * h);
                Some((r, self.gap_mm + h - r))
            }
            _ => None,
        }
    }

    /// Exact volume, mm³: π r² h; π h² (3R − h) / 3 = π h (3a² + h²) / 6; xyz.
    pub fn volume_mm3(&self) -> f64 {
        use std::f64::consts::PI;
        match self.shape {
            CapShape::Cylinder {
                radius_mm: r,
                height_mm: h,
            } => PI * r * r * h,
            CapShape::Dome {
                radius_mm: a,
                height_mm: h,
            } => PI * h * (3.0 * a * a + h * h) / 6.0,
            CapShape::Box { size_mm: s } => s[0] * s[1] * s[2],
            CapShape::Frustum {
                bottom_radius_mm: a,
                top_radius_mm: b,
                height_mm: h,
            } => PI * h * (a * a + a * b + b * b) / 3.0,
        }
    }

    /// Axis-aligned bounds (min, max), mm.
    pub fn bounds(&self) -> (DVec3, DVec3) {
        let g = self.gap_mm;
        match self.shape {
            CapShape::Cylinder {
                radius_mm: r,
                height_mm: h,
            } => (DVec3::new(-r, -r, g), DVec3::new(r, r, g + h)),
            CapShape::Dome { height_mm: h, .. } => {
                let e = self.top_half_extent_mm()[0];
                (DVec3::new(-e, -e, g), DVec3::new(e, e, g + h))
            }
            CapShape::Box { size_mm: s } => (
                DVec3::new(-s[0] / 2.0, -s[1] / 2.0, g),
                DVec3::new(s[0] / 2.0, s[1] / 2.0, g + s[2]),
            ),
            CapShape::Frustum {
                bottom_radius_mm: a,
                top_radius_mm: b,
                height_mm: h,
            } => {
                let r = a.max(b);
                (DVec3::new(-r, -r, g), DVec3::new(r, r, g + h))
            }
        }
    }

    /// Half extents in x, y of the face tagged `CapTop` (for a dome, of its
    /// curved surface: a, or R when h > a).
    pub fn top_half_extent_mm(&self) -> [f64; 2] {
        match self.shape {
            CapShape::Cylinder { radius_mm: r, .. } => [r, r],
            CapShape::Dome {
                radius_mm: a,
                height_mm: h,
            } => {
                let e = if h > a {
                    (a * a + h * h) / (2.0 * h)
                } else {
                    a
                };
                [e, e]
            }
            CapShape::Box { size_mm: s } => [s[0] / 2.0, s[1] / 2.0],
            CapShape::Frustum {
                top_radius_mm: b, ..
            } => [b, b],
        }
    }

    /// How far p lies outside the body, mm (≤ 0 inside; the largest
    /// violated constraint, not the Euclidean distance).
    pub fn outside_by(&self, p: DVec3) -> f64 {
        let g = self.gap_mm;
        match self.shape {
            CapShape::Cylinder {
                radius_mm: r,
                height_mm: h,
            } => ((p.x * p.x + p.y * p.y).sqrt() - r)
                .max(g - p.z)
                .max(p.z - g - h),
            CapShape::Dome { .. } => {
                let (r, zc) = self.dome_sphere().unwrap_or((0.0, 0.0));
                ((p - DVec3::new(0.0, 0.0, zc)).length() - r).max(g - p.z)
            }
            CapShape::Box { size_mm: s } => (p.x.abs() - s[0] / 2.0)
                .max(p.y.abs() - s[1] / 2.0)
                .max(g - p.z)
                .max(p.z - g - s[2]),
            CapShape::Frustum { height_mm: h, .. } => {
                let (r0, z0, k, _) = self.frustum_cone().unwrap_or_default();
                ((p.x * p.x + p.y * p.y).sqrt() - (r0 + k * (p.z - z0)))
                    .max(g - p.z)
                    .max(p.z - g - h)
            }
        }
    }

    /// For a cylinder, the shape as the transport traces it. None for
    /// other shapes.
    pub fn cylinder(&self) -> Option<Cylinder> {
        match self.shape {
            CapShape::Cylinder {
                radius_mm,
                height_mm,
            } => Some(Cylinder {
                radius_mm,
                z_bottom_mm: self.gap_mm,
                z_top_mm: self.gap_mm + height_mm,
            }),
            _ => None,
        }
    }

    /// Whether p is in the closed body.
    pub fn contains(&self, p: DVec3) -> bool {
        let g = self.gap_mm;
        match self.shape {
            CapShape::Cylinder { .. } => self.cylinder().is_some_and(|c| c.contains(p)),
            CapShape::Dome { .. } => {
                let (r, zc) = self.dome_sphere().unwrap_or((0.0, 0.0));
                p.z >= g && (p - DVec3::new(0.0, 0.0, zc)).length_squared() <= r * r
            }
            CapShape::Box { size_mm: s } => {
                p.x.abs() <= s[0] / 2.0 && p.y.abs() <= s[1] / 2.0 && p.z >= g && p.z <= g + s[2]
            }
            CapShape::Frustum { .. } => self.outside_by(p) <= 0.0,
        }
    }

    /// The interval in which the line `o + t d` is inside the body, with the
    /// surface at each end, or None if the line misses the body.
    pub fn interval(&self, o: DVec3, d: DVec3) -> Option<Interval> {
        let g = self.gap_mm;
        let mut iv = Interval::all();
        match self.shape {
            CapShape::Cylinder { height_mm: h, .. } | CapShape::Frustum { height_mm: h, .. } => {
                iv.slab(
                    o.z,
                    d.z,
                    g,
                    g + h,
                    SurfaceTag::CapBottom,
                    SurfaceTag::CapTop,
                    Face::ZLo,
                    Face::ZHi,
                )?;
                let (t0, t1, face) = match (self.shape, self.frustum_cone()) {
                    (CapShape::Cylinder { radius_mm: r, .. }, _) => {
                        let (t0, t1) = circle_roots(o.x, o.y, d.x, d.y, r)?;
                        (t0, t1, Face::Radial)
                    }
                    (_, Some((r0, z0, k, _))) => {
                        let (t0, t1) = crate::cone::cone_interval(o, d, r0, z0, k)?;
                        (t0, t1, Face::Cone)
                    }
                    _ => return None,
                };
                iv.clip(t0, t1, SurfaceTag::CapSide, face)?;
            }
            CapShape::Dome { .. } => {
                let (r, zc) = self.dome_sphere()?;
                iv.half_space_z_ge(o.z, d.z, g)?;
                let (t0, t1) = sphere_roots(o - DVec3::new(0.0, 0.0, zc), d, r)?;
                iv.clip(t0, t1, SurfaceTag::CapTop, Face::Sphere)?;
            }
            CapShape::Box { size_mm: s } => {
                let (hx, hy) = (s[0] / 2.0, s[1] / 2.0);
                iv.slab(
                    o.x,
                    d.x,
                    -hx,
                    hx,
                    SurfaceTag::CapSide,
                    SurfaceTag::CapSide,
                    Face::XLo,
                    Face::XHi,
                )?;
                iv.slab(
                    o.y,
                    d.y,
                    -hy,
                    hy,
                    SurfaceTag::CapSide,
                    SurfaceTag::CapSide,
                    Face::YLo,
                    Face::YHi,
                )?;
                iv.slab(
                    o.z,
                    d.z,
                    g,
                    g + s[2],
                    SurfaceTag::CapBottom,
                    SurfaceTag::CapTop,
                    Face::ZLo,
                    Face::ZHi,
                )?;
            }
        }
        if iv.t_in > iv.t_out {
            return None;
        }
        Some(iv)
    }

    /// Moves a point computed as o + t d onto the surface `face` exactly (to
    /// rounding) and returns it with the outward unit normal there.
    pub fn surface_point(&self, p: DVec3, face: Face) -> (DVec3, DVec3) {
        let g = self.gap_mm;
        let (lo, hi) = self.bounds();
        let mut q = p;
        let n = match face {
            Face::XLo => {
                q.x = lo.x;
                DVec3::NEG_X
            }
            Face::XHi => {
                q.x = hi.x;
                DVec3::X
            }
            Face::YLo => {
                q.y = lo.y;
                DVec3::NEG_Y
            }
            Face::YHi => {
                q.y = hi.y;
                DVec3::Y
            }
            Face::ZLo => {
                q.z = g;
                DVec3::NEG_Z
            }
            Face::ZHi => {
                q.z = hi.z;
                DVec3::Z
            }
            Face::Radial => {
                let r = match self.shape {
                    CapShape::Cylinder { radius_mm, .. } => radius_mm,
                    _ => hi.x,
                };
                let rho = (q.x * q.x + q.y * q.y).sqrt();
                if rho > 0.0 {
                    q.x *= r / rho;
                    q.y *= r / rho;
                }
                q.z = q.z.clamp(lo.z, hi.z);
                DVec3::new(q.x, q.y, 0.0).normalize_or(DVec3::X)
            }
            Face::Sphere => {
                let (r, zc) = self.dome_sphere().unwrap_or((1.0, 0.0));
                let c = DVec3::new(0.0, 0.0, zc);
                let v = q - c;
                let len = v.length();
                if len > 0.0 {
                    q = c + v * (r / len);
                }
                if q.z < g {
                    q.z = g;
                }
                (q - c).normalize_or(DVec3::Z)
            }
            Face::Cone => {
                let (r0, z0, k, z1) = self.frustum_cone().unwrap_or((1.0, 0.0, 0.0, 1.0));
                let (point, normal) = crate::cone::cone_surface_point(q, r0, z0, k, z0, z1);
                q = point;
                normal
            }
        };
        // Keep the other coordinates inside the bounds (they can stray by an
        // ulp at an edge).
        if !matches!(face, Face::Sphere | Face::Radial | Face::Cone) {
            q = q.clamp(lo, hi);
        }
        (q, n)
    }
}

/// The cap cylinder as the transport traces it: radius `radius_mm` about
/// the z axis between the planes `z_bottom_mm` and `z_top_mm`, answering
/// from the side a photon is on ([`Cylinder::exit`] from inside,
/// [`Cylinder::entry`] from outside). This side-aware form is robust for
/// rays that start on the surface (after a reflection or refraction) and
/// needs no ray offset; [`Cylinder::exit`] answers a flight that ends inside
/// (the common case) without a surface test: the body is convex, so a
/// segment whose two ends are inside stays inside.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cylinder {
    /// Radius about the z axis, mm.
    pub radius_mm: f64,
    /// Bottom plane (the cap's base, z = gap), mm.
    pub z_bottom_mm: f64,
    /// Top plane, mm; > `z_bottom_mm`.
    pub z_top_mm: f64,
}

impl Cylinder {
    /// Nearest point where a ray from *inside* leaves, with 0 < t ≤ t_max.
    #[inline(always)]
    pub fn exit(&self, origin: DVec3, dir: DVec3, t_max: f64) -> Option<crate::Hit> {
        // The common case (most flights end inside), inlined into the
        // transport loop; the surface test stays out of line.
        let end = origin + t_max * dir;
        if end.z < self.z_top_mm
            && end.z > self.z_bottom_mm
            && end.x * end.x + end.y * end.y < self.radius_mm * self.radius_mm
        {
            return None;
        }
        self.exit_test(origin, dir, t_max)
    }

    #[inline(never)]
    fn exit_test(&self, origin: DVec3, dir: DVec3, t_max: f64) -> Option<crate::Hit> {
        let mut best = f64::INFINITY;
        let mut tag = SurfaceTag::CapSide;
        if dir.z > 0.0 {
            best = (self.z_top_mm - origin.z) / dir.z;
            tag = SurfaceTag::CapTop;
        } else if dir.z < 0.0 {
            best = (self.z_bottom_mm - origin.z) / dir.z;
            tag = SurfaceTag::CapBottom;
        }
        // Leaving root of |o_xy + t d_xy|² = r².
        let a = dir.x * dir.x + dir.y * dir.y;
        if a > 0.0 {
            let b = origin.x * dir.x + origin.y * dir.y;
            let c = origin.x * origin.x + origin.y * origin.y - self.radius_mm * self.radius_mm;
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
        Some(Self::hit_at(origin, dir, t, tag))
    }

    /// Nearest point where a ray from *outside* enters, with 0 < t ≤ t_max:
    /// the ray clipped against the slab and the infinite cylinder, the entry
    /// the largest entering t, valid if below the smallest leaving t.
    #[inline]
    pub fn entry(&self, origin: DVec3, dir: DVec3, t_max: f64) -> Option<crate::Hit> {
        let mut t_in = 0.0f64;
        let mut t_out = t_max;
        let mut tag = None;
        if dir.z != 0.0 {
            let ta = (self.z_bottom_mm - origin.z) / dir.z;
            let tb = (self.z_top_mm - origin.z) / dir.z;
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
        } else if origin.z < self.z_bottom_mm || origin.z > self.z_top_mm {
            return None;
        }
        let a = dir.x * dir.x + dir.y * dir.y;
        let c = origin.x * origin.x + origin.y * origin.y - self.radius_mm * self.radius_mm;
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
        Some(Self::hit_at(origin, dir, t_in, tag))
    }

    /// The hit at `t` on the face `tag`, with its outward normal.
    #[inline]
    fn hit_at(origin: DVec3, dir: DVec3, t: f64, tag: SurfaceTag) -> crate::Hit {
        let p = origin + t * dir;
        let normal = match tag {
            SurfaceTag::CapTop => DVec3::Z,
            SurfaceTag::CapBottom => DVec3::NEG_Z,
            _ => DVec3::new(p.x, p.y, 0.0).normalize_or(DVec3::X),
        };
        crate::Hit {
            t,
            point: p,
            normal,
            tag,
        }
    }

    /// Whether `p` is inside (boundary included).
    #[inline]
    pub fn contains(&self, p: DVec3) -> bool {
        p.z >= self.z_bottom_mm
            && p.z <= self.z_top_mm
            && p.x * p.x + p.y * p.y <= self.radius_mm * self.radius_mm
    }
}

/// Which analytic surface bounds an interval end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Face {
    /// The plane x = x_min of a box.
    XLo,
    /// The plane x = x_max of a box.
    XHi,
    /// The plane y = y_min of a box.
    YLo,
    /// The plane y = y_max of a box.
    YHi,
    /// The bottom plane z = z_min (a box or the base of any cap).
    ZLo,
    /// The top plane z = z_max (of a box or cylinder).
    ZHi,
    /// The curved side of a cylinder.
    Radial,
    /// The curved surface of a dome.
    Sphere,
    /// The conical side of a frustum.
    Cone,
}

/// Where a line is inside a convex body: t_in ≤ t ≤ t_out, with the surface
/// (tag, face) at each end; ±∞ where no surface bounds it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Parameter where the line enters, mm along the ray; −∞ if unbounded.
    pub t_in: f64,
    /// Surface at the entry.
    pub tag_in: SurfaceTag,
    /// Analytic face at the entry.
    pub face_in: Face,
    /// Parameter where the line leaves, mm along the ray; +∞ if unbounded.
    pub t_out: f64,
    /// Surface at the exit.
    pub tag_out: SurfaceTag,
    /// Analytic face at the exit.
    pub face_out: Face,
}

impl Interval {
    fn all() -> Self {
        Interval {
            t_in: f64::NEG_INFINITY,
            tag_in: SurfaceTag::Surface,
            face_in: Face::ZLo,
            t_out: f64::INFINITY,
            tag_out: SurfaceTag::Surface,
            face_out: Face::ZHi,
        }
    }

    fn clip(&mut self, t0: f64, t1: f64, tag: SurfaceTag, face: Face) -> Option<()> {
        self.clip2(t0, t1, tag, tag, face, face)
    }

    fn clip2(
        &mut self,
        t0: f64,
        t1: f64,
        tag0: SurfaceTag,
        tag1: SurfaceTag,
        f0: Face,
        f1: Face,
    ) -> Option<()> {
        if t0 > self.t_in {
            self.t_in = t0;
            self.tag_in = tag0;
            self.face_in = f0;
        }
        if t1 < self.t_out {
            self.t_out = t1;
            self.tag_out = tag1;
            self.face_out = f1;
        }
        (self.t_in <= self.t_out).then_some(())
    }

    /// lo ≤ o + t d ≤ hi along one axis.
    #[allow(clippy::too_many_arguments)]
    fn slab(
        &mut self,
        o: f64,
        d: f64,
        lo: f64,
        hi: f64,
        tag_lo: SurfaceTag,
        tag_hi: SurfaceTag,
        f_lo: Face,
        f_hi: Face,
    ) -> Option<()> {
        if d == 0.0 {
            return (o >= lo && o <= hi).then_some(());
        }
        let ta = (lo - o) / d;
        let tb = (hi - o) / d;
        if d > 0.0 {
            self.clip2(ta, tb, tag_lo, tag_hi, f_lo, f_hi)
        } else {
            self.clip2(tb, ta, tag_hi, tag_lo, f_hi, f_lo)
        }
    }

    /// z ≥ lo (the dome's base plane).
    fn half_space_z_ge(&mut self, oz: f64, dz: f64, lo: f64) -> Option<()> {
        if dz == 0.0 {
            return (oz >= lo).then_some(());
        }
        let t = (lo - oz) / dz;
        if dz > 0.0 {
            self.clip2(
                t,
                f64::INFINITY,
                SurfaceTag::CapBottom,
                SurfaceTag::CapBottom,
                Face::ZLo,
                Face::ZLo,
            )
        } else {
            self.clip2(
                f64::NEG_INFINITY,
                t,
                SurfaceTag::CapBottom,
                SurfaceTag::CapBottom,
                Face::ZLo,
                Face::ZLo,
            )
        }
    }
}

/// Roots of a t² + 2 b t + c = 0 given a > 0, c and the non-negative
/// discriminant-over-a `disc` = (b² − a c)/a, computed without cancellation.
fn roots(a: f64, b: f64, c: f64, disc: f64) -> Option<(f64, f64)> {
    if disc < 0.0 || !disc.is_finite() {
        return None;
    }
    let s = (a * disc).sqrt();
    let q = -(b + s.copysign(b));
    if q == 0.0 {
        // b = 0 and a tangent line: touching, not entering.
        return None;
    }
    let (t0, t1) = (q / a, c / q);
    Some(if t0 <= t1 { (t0, t1) } else { (t1, t0) })
}

/// x² + y² ≤ r² along the line (ox + t dx, oy + t dy); the whole line if it is
/// parallel to the axis and inside.
fn circle_roots(ox: f64, oy: f64, dx: f64, dy: f64, r: f64) -> Option<(f64, f64)> {
    let a = dx * dx + dy * dy;
    let c = ox * ox + oy * oy - r * r;
    if a == 0.0 {
        return (c <= 0.0).then_some((f64::NEG_INFINITY, f64::INFINITY));
    }
    let b = ox * dx + oy * dy;
    // Perpendicular offset of the line from the axis: l = f − (b/a) d.
    let (lx, ly) = (ox - b / a * dx, oy - b / a * dy);
    let disc = r * r - (lx * lx + ly * ly);
    roots(a, b, c, disc)
}

/// |f + t d| ≤ r (f = origin − centre).
fn sphere_roots(f: DVec3, d: DVec3, r: f64) -> Option<(f64, f64)> {
    let a = d.length_squared();
    if a == 0.0 {
        return None;
    }
    let b = f.dot(d);
    let l = f - d * (b / a);
    let disc = r * r - l.length_squared();
    roots(a, b, f.length_squared() - r * r, disc)
}
