//! The die on the floor z = 0 (docs/reference.md `[die]`): the flat die top
//! of the paper (thickness 0) or an opaque box die standing on the floor,
//! and where light meets it.
//!
//! A box die is the box |x| ≤ w/2, |y| ≤ d/2, 0 ≤ z ≤ t. It is traced as the
//! cap crate's own box shape ([`CapShape::Box`] at gap 0, the same slab
//! intersection [`Cap::interval`]), so there is one box intersection in the
//! crate. Light meets it from outside only: [`Die::box_entry`].
//!
//! Where a box die may stand ([`Die::check_in_cap`], [`Die::check_in_cup`]):
//! - in the binder (the cap's base on the floor, gap 0): lower than the cap
//!   and with all eight corners inside it (its foot inside the cap's bottom
//!   face);
//! - under an air gap (gap > 0): lower than the gap, its foot inside the
//!   cap's bottom face seen from below;
//! - in a reflector cup: its foot inside the wall's foot, lower than the rim.

use glam::DVec3;

use crate::cone::{Cup, CUP_FIT_TOLERANCE};
use crate::shape::{check_len, Cap, CapShape, Face};
use crate::{GeometryError, Hit, Ray, SurfaceTag};

/// The die on the floor z = 0: the flat die top |x| ≤ w/2, |y| ≤ d/2 at
/// z = 0 (thickness 0, the paper's die), or an opaque box of that
/// footprint standing on the floor, 0 ≤ z ≤ thickness.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Die {
    /// Footprint [w, d] in x and y, mm; both > 0.
    pub size_mm: [f64; 2],
    /// Height of the box above the floor, mm; 0 = the flat die top.
    pub thickness_mm: f64,
}

impl Die {
    /// Die thickness when the scene does not give one, mm: the flat die.
    pub const DEFAULT_THICKNESS_MM: f64 = 0.0;

    /// A validated die; `thickness_mm` absent = [`Die::DEFAULT_THICKNESS_MM`].
    pub fn new(size_mm: [f64; 2], thickness_mm: Option<f64>) -> Result<Die, GeometryError> {
        check_len("die.size_mm[0]", size_mm[0])?;
        check_len("die.size_mm[1]", size_mm[1])?;
        let t = thickness_mm.unwrap_or(Self::DEFAULT_THICKNESS_MM);
        if !(t.is_finite() && t >= 0.0) {
            return Err(GeometryError::InvalidShape(format!(
                "die.thickness_mm must be a finite height in mm, 0 (the flat die top) or more, got {t}"
            )));
        }
        Ok(Die {
            size_mm,
            thickness_mm: t,
        })
    }

    /// Whether the die is an opaque box (thickness > 0) rather than the
    /// flat die top.
    pub fn is_box(&self) -> bool {
        self.thickness_mm > 0.0
    }

    /// How deep below the floor the mesh draws a flat die's body, mm: the
    /// transport sees only its top face at z = 0.
    pub const FLAT_DIE_DRAWN_DEPTH_MM: f64 = 0.1;

    /// The corners (low, high) of the die's body as the mesh draws it: the
    /// box 0 ≤ z ≤ thickness, or for the flat die a slab of
    /// [`Die::FLAT_DIE_DRAWN_DEPTH_MM`] under its top face at z = 0.
    pub fn body_bounds_mm(&self) -> (DVec3, DVec3) {
        let [w, d] = self.size_mm;
        let (z0, z1) = if self.is_box() {
            (0.0, self.thickness_mm)
        } else {
            (-Self::FLAT_DIE_DRAWN_DEPTH_MM, 0.0)
        };
        (
            DVec3::new(-w / 2.0, -d / 2.0, z0),
            DVec3::new(w / 2.0, d / 2.0, z1),
        )
    }

    /// The height of the die's top face (where the source's top emission
    /// starts), mm: the thickness (0 for the flat die).
    pub fn top_z_mm(&self) -> f64 {
        self.thickness_mm
    }

    /// The box die as a box body at gap 0 (the shape the cap crate traces).
    fn box_body(&self) -> Cap {
        Cap {
            shape: CapShape::Box {
                size_mm: [self.size_mm[0], self.size_mm[1], self.thickness_mm],
            },
            gap_mm: 0.0,
        }
    }

    /// Where a ray from *outside* a box die first meets it, with
    /// 0 < t ≤ `t_max`: the point (exactly on the face), the face's outward
    /// normal and its tag (`DieTop`, `DieSide`, `DieBottom`). None for a flat
    /// die (it has no body above the floor), a ray that misses, or one that
    /// starts on a face moving away from it (after a bounce: t ≤ 0 there).
    #[inline]
    pub fn box_entry(&self, origin: DVec3, dir: DVec3, t_max: f64) -> Option<Hit> {
        if !self.is_box() {
            return None;
        }
        let body = self.box_body();
        let iv = body.interval(origin, dir)?;
        if !(iv.t_in > 0.0 && iv.t_in <= t_max) {
            return None;
        }
        let (point, normal) = body.surface_point(origin + iv.t_in * dir, iv.face_in);
        let tag = match iv.face_in {
            Face::ZHi => SurfaceTag::DieTop,
            Face::ZLo => SurfaceTag::DieBottom,
            _ => SurfaceTag::DieSide,
        };
        Some(Hit {
            t: iv.t_in,
            point,
            normal,
            tag,
        })
    }

    /// The four side faces' total area, mm²: 2 (w + d) t (0 for a flat die).
    pub fn side_area_mm2(&self) -> f64 {
        2.0 * (self.size_mm[0] + self.size_mm[1]) * self.thickness_mm
    }

    /// Checks that a box die stands where light can reach it only through
    /// the binder or the air (see the module doc): in the binder (gap 0)
    /// lower than the cap with its corners inside it; under a gap, lower
    /// than the gap with its foot under the cap's bottom face. A flat die
    /// passes (today's scenes: its top may be larger than the cap's base).
    /// The error names the key and the fix.
    pub fn check_in_cap(&self, cap: &Cap) -> Result<(), GeometryError> {
        if !self.is_box() {
            return Ok(());
        }
        let bad = |m: String| Err(GeometryError::InvalidShape(m));
        let t = self.thickness_mm;
        let g = cap.gap_mm;
        let (_, hi) = cap.bounds();
        let [w, d] = self.size_mm;
        let tol = CUP_FIT_TOLERANCE * hi.x.abs().max(hi.y.abs()).max(hi.z).max(t);
        let corners = |z: f64| {
            [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)]
                .map(|(sx, sy)| DVec3::new(sx * w / 2.0, sy * d / 2.0, z))
        };
        let foot_outside = |z: f64| corners(z).iter().any(|p| cap.outside_by(*p) > tol);
        if g > 0.0 {
            if t >= g {
                return bad(format!(
                    "die.thickness_mm = {t} reaches the cap (cap.gap_mm = {g}): set cap.gap_mm = 0 to \
                     embed the die in the binder or raise the gap above the die (cap.gap_mm > {t})"
                ));
            }
            if foot_outside(g) {
                return bad(format!(
                    "the box die (die.size_mm = [{w}, {d}]) is wider than the cap's bottom face above \
                     it: its corners leave the cap's base; give a smaller die.size_mm or a wider cap"
                ));
            }
            return Ok(());
        }
        if t >= hi.z {
            return bad(format!(
                "die.thickness_mm = {t} is as tall as or taller than the cap it sits in (its top at \
                 z = {} mm): give die.thickness_mm < {} or a taller cap",
                hi.z, hi.z
            ));
        }
        if foot_outside(0.0) {
            return bad(format!(
                "the box die (die.size_mm = [{w}, {d}]) reaches {} mm from the axis at its corners, \
                 outside the cap's bottom face: give a smaller die.size_mm or a wider cap",
                0.5 * w.hypot(d)
            ));
        }
        if foot_outside(t) {
            return bad(format!(
                "the box die's top corners (z = die.thickness_mm = {t}) stick out of the cap: give a \
                 thinner or smaller die, or a larger cap"
            ));
        }
        Ok(())
    }

    /// Checks that the die fits the reflector cup: its foot on the cup's
    /// floor ([`Cup::check_die`]) and a box die lower than the rim.
    pub fn check_in_cup(&self, cup: &Cup) -> Result<(), GeometryError> {
        cup.check_die(self.size_mm)?;
        if self.is_box() && self.thickness_mm >= cup.height_mm {
            return Err(GeometryError::InvalidShape(format!(
                "die.thickness_mm = {} is as tall as or taller than the cup (reflector.height_mm = {}): \
                 give a thinner die or a taller reflector",
                self.thickness_mm, cup.height_mm
            )));
        }
        Ok(())
    }
}

/// The floor z = 0 seen from above: the die top inside the die's footprint
/// (|x| ≤ w/2, |y| ≤ d/2, tag `DieTop`), the optional substrate plane around
/// it (tag `Substrate`). Returns the crossing of a downward ray started at
/// z > 0 with t in (0, t_max], normal +z; None for rays going up or level,
/// or when the point is off the die and there is no substrate.
pub fn floor_hit(ray: &Ray, t_max: f64, die: Option<&Die>, substrate: bool) -> Option<Hit> {
    if !(ray.dir.z < 0.0 && ray.origin.z > 0.0) {
        return None;
    }
    let t = -ray.origin.z / ray.dir.z;
    if !(t > 0.0 && t <= t_max) {
        return None;
    }
    let mut point = ray.origin + ray.dir * t;
    point.z = 0.0;
    let on_die = die.is_some_and(|d| {
        point.x.abs() <= d.size_mm[0] / 2.0 && point.y.abs() <= d.size_mm[1] / 2.0
    });
    let tag = if on_die {
        SurfaceTag::DieTop
    } else if substrate {
        SurfaceTag::Substrate
    } else {
        return None;
    };
    Some(Hit {
        t,
        point,
        normal: DVec3::Z,
        tag,
    })
}
