//! # geometry — the cap, the die, tagged meshes and ray intersection
//!
//! Shapes of SPEC §5 (`cylinder`, `dome`, `box`, a user's `mesh`), meshed into
//! closed, outward-oriented triangle meshes whose faces carry a
//! [`SurfaceTag`], PLY reading and writing, a BVH with a watertight
//! ray–triangle test, and exact analytic intersection of the same shapes.
//!
//! Coordinates are millimetres; z is up, the die top is z = 0 and the cap
//! bottom is z = gap.
//!
//! The geometry helper owns this crate; the types in this file are the
//! contract with `trace` and may grow, but their meaning must not change.

pub use glam::DVec3;

/// Which surface of the scene a face (or a hit) belongs to. The numeric value
/// is the per-face `tag` property in our PLY files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[repr(u8)]
pub enum SurfaceTag {
    CapTop = 0,
    CapSide = 1,
    CapBottom = 2,
    DieTop = 3,
    DieSide = 4,
    DieBottom = 5,
    Substrate = 6,
    /// A user mesh without tags: one surface.
    Surface = 7,
}

/// A ray `origin + t · dir`, `dir` of unit length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    pub origin: DVec3,
    pub dir: DVec3,
}

/// The nearest intersection of a ray with a closed body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Distance along the ray, mm.
    pub t: f64,
    pub point: DVec3,
    /// Unit geometric normal pointing out of the body.
    pub normal: DVec3,
    pub tag: SurfaceTag,
}

/// Errors of the geometry crate.
#[derive(Debug, thiserror::Error)]
pub enum GeometryError {
    #[error("invalid shape: {0}")]
    InvalidShape(String),
    #[error("invalid mesh: {0}")]
    InvalidMesh(String),
}

/// A closed body the transport moves photons in and out of. Owned by the
/// geometry work; this stub fixes the API trace uses.
#[derive(Debug, Clone)]
pub struct Body {
    _private: (),
}

impl Body {
    /// Nearest intersection with t in (0, t_max], or None.
    pub fn intersect(&self, ray: &Ray, t_max: f64) -> Option<Hit> {
        let _ = (ray, t_max);
        unimplemented!("geometry not written yet")
    }

    /// Whether a point is inside the body.
    pub fn contains(&self, p: DVec3) -> bool {
        let _ = p;
        unimplemented!("geometry not written yet")
    }
}
