//! # geometry — the cap, the die, tagged meshes and ray intersection
//!
//! Shapes of docs/reference.md (`cylinder`, `dome`, `box`, a user's `mesh`), meshed into
//! closed, outward-oriented triangle meshes whose faces carry a
//! [`SurfaceTag`], PLY reading and writing, a BVH with a watertight
//! ray–triangle test, and exact analytic intersection of the same shapes.
//!
//! Coordinates are millimetres; z is up, the die top is z = 0 and the cap
//! bottom is z = gap.
//!
//! ## Code map
//! - [`shape`]: [`Cap`] (= [`CapShape`] + gap) and [`Die`], validated
//!   constructors, exact volume, and the convex-interval intersection;
//!   [`Cylinder`], the cap cylinder as the transport traces it (exit from
//!   inside, entry from outside, a flight ending inside answered without a
//!   surface test).
//! - [`cone`]: the cone of the `frustum` cap and of the reflector
//!   [`Cup`] (whose inside is that frustum; [`Cup::exit`], [`Cup::check_cap`]);
//!   [`CupWall`], the wall as the transport traces it: the exact cone or
//!   the BVH of its triangles, with the same `exit` answer.
//! - [`mesh`]: [`TaggedMesh`], [`mesh_cap`] / [`mesh_die`] / [`mesh_cup`] at a
//!   [`MeshResolution`], [`TaggedMesh::check_closed_oriented`],
//!   [`TaggedMesh::check_cup_surface`] (the cup: open, closing into a volume).
//! - [`bvh`]: binned-SAH BVH + watertight ray–triangle test.
//! - [`ply`]: the PLY contract of the mesh stage (bytes in/out, `# Format`),
//!   [`read_scene_meshes`] → [`SceneMeshes`] (cap, die, cup, declared exact
//!   shape, warnings).
//! - [`Body`] (this file): the closed cap the transport moves photons in,
//!   analytic or mesh, with [`offset_ray_origin`] for restarting rays.
//!
//! ## Using a body in a transport
//! ```
//! use geometry::{offset_ray_origin, Body, Cap, CapShape, DVec3, Ray};
//! let cap = Cap::new(CapShape::Cylinder { radius_mm: 1.25, height_mm: 0.25 }, 0.005).unwrap();
//! let body = Body::analytic(cap).unwrap();
//! let p = DVec3::new(0.1, 0.0, 0.1); // inside
//! let d = DVec3::new(0.6, 0.0, 0.8);
//! let hit = body.intersect(&Ray { origin: p, dir: d }, f64::INFINITY).unwrap();
//! assert!(hit.normal.dot(d) > 0.0); // leaving through the top
//! // Reflect back inside and continue from an offset origin (never hit.point).
//! let r = d - hit.normal * (2.0 * d.dot(hit.normal));
//! let o = offset_ray_origin(hit.point, hit.normal, r);
//! assert!(body.contains(o));
//! let next = body.intersect(&Ray { origin: o, dir: r }, f64::INFINITY).unwrap();
//! assert!(next.t > 0.0);
//! ```
//!
//! Architecture invariant: no file or console I/O here; [`ply`] works on
//! byte slices and returns warnings to the caller.
//!
//! The geometry helper owns this crate; the types in this file are the
//! contract with `trace` and may grow, but their meaning must not change.

#![warn(missing_docs)]

pub use glam::DVec3;

pub mod bvh;
pub mod cone;
pub mod die;
pub mod mesh;
pub mod ply;
pub mod shape;

use std::sync::Arc;

pub use cone::{Cup, CupExit, CupWall, CUP_FIT_TOLERANCE};
pub use mesh::{mesh_cap, mesh_cup, mesh_die, MeshResolution, TaggedMesh};
pub use ply::{
    check_mesh_fits_cap, check_mesh_fits_cup, read_scene_meshes, write_scene_meshes,
    write_scene_meshes_stamped, write_scene_meshes_with, write_scene_ply, PlyEncoding, SceneMeshes,
};
pub use shape::{floor_hit, Cap, CapShape, Cylinder, Die};

/// Which surface of the scene a face (or a hit) belongs to. The numeric value
/// is the per-face `tag` property in our PLY files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[repr(u8)]
pub enum SurfaceTag {
    /// The cap's top: the flat top of a cylinder or box, the curved surface of a dome.
    CapTop = 0,
    /// The cap's side: the curved side of a cylinder, the four side faces of a box.
    CapSide = 1,
    /// The cap's flat base, at z = gap.
    CapBottom = 2,
    /// The die's top face, z = 0: where the source photons start.
    DieTop = 3,
    /// The die's four side faces.
    DieSide = 4,
    /// The die body's bottom face (z = 0 for a box die; the drawn slab's bottom for a flat die).
    DieBottom = 5,
    /// The substrate plane z = 0 around the die (see [`floor_hit`]); in a
    /// scene PLY, the reflector cup's floor (body 2; its faces point up, into the cup).
    Substrate = 6,
    /// A user mesh without tags: one surface.
    Surface = 7,
    /// The reflector cup's conical wall (body 2 of a scene PLY; its faces
    /// point into the cup).
    ReflectorWall = 8,
}

impl SurfaceTag {
    /// Every tag, in numeric order.
    pub const ALL: [SurfaceTag; 9] = [
        SurfaceTag::CapTop,
        SurfaceTag::CapSide,
        SurfaceTag::CapBottom,
        SurfaceTag::DieTop,
        SurfaceTag::DieSide,
        SurfaceTag::DieBottom,
        SurfaceTag::Substrate,
        SurfaceTag::Surface,
        SurfaceTag::ReflectorWall,
    ];

    /// The numeric value (the PLY `tag` property).
    pub fn value(self) -> u8 {
        self as u8
    }

    /// The tag of a numeric value (the PLY `tag` property); `None` if no tag has it.
    pub fn from_value(v: u8) -> Option<SurfaceTag> {
        Self::ALL.get(v as usize).copied()
    }

    /// The snake_case name used in PLY headers (`comment tag 0 cap_top`).
    pub fn name(self) -> &'static str {
        match self {
            SurfaceTag::CapTop => "cap_top",
            SurfaceTag::CapSide => "cap_side",
            SurfaceTag::CapBottom => "cap_bottom",
            SurfaceTag::DieTop => "die_top",
            SurfaceTag::DieSide => "die_side",
            SurfaceTag::DieBottom => "die_bottom",
            SurfaceTag::Substrate => "substrate",
            SurfaceTag::Surface => "surface",
            SurfaceTag::ReflectorWall => "reflector_wall",
        }
    }

    /// The tag of a snake_case name (see [`SurfaceTag::name`]); `None` if unknown.
    pub fn from_name(s: &str) -> Option<SurfaceTag> {
        Self::ALL.into_iter().find(|t| t.name() == s)
    }

    /// Whether the tag belongs to the cap body (`Surface` counts: a user's
    /// untagged cap mesh).
    pub fn is_cap(self) -> bool {
        matches!(
            self,
            SurfaceTag::CapTop | SurfaceTag::CapSide | SurfaceTag::CapBottom | SurfaceTag::Surface
        )
    }

    /// Whether the tag belongs to the reflector cup's open surface (the
    /// wall and the floor around the die).
    pub fn is_cup(self) -> bool {
        matches!(self, SurfaceTag::ReflectorWall | SurfaceTag::Substrate)
    }

    /// Whether the tag belongs to the die body.
    pub fn is_die(self) -> bool {
        matches!(
            self,
            SurfaceTag::DieTop | SurfaceTag::DieSide | SurfaceTag::DieBottom
        )
    }
}

/// A ray `origin + t · dir`, `dir` of unit length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    /// Start point, mm.
    pub origin: DVec3,
    /// Direction, unit length.
    pub dir: DVec3,
}

/// The nearest intersection of a ray with a closed body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Distance along the ray, mm.
    pub t: f64,
    /// The hit point on the surface, mm.
    pub point: DVec3,
    /// Unit geometric normal pointing out of the body.
    pub normal: DVec3,
    /// The surface hit.
    pub tag: SurfaceTag,
}

/// Errors of the geometry crate.
#[derive(Debug, thiserror::Error)]
pub enum GeometryError {
    /// A shape, die or mesh resolution with a bad dimension (the message names the key).
    #[error("invalid shape: {0}")]
    InvalidShape(String),
    /// A mesh that is not a closed, outward-oriented body (the message names the first defect).
    #[error("invalid mesh: {0}")]
    InvalidMesh(String),
    /// A PLY file that cannot be read: `source` names the file.
    #[error("{source_name}: {message}")]
    Ply {
        /// The name of the PLY file (or other source) for the message.
        source_name: String,
        /// What is wrong in it.
        message: String,
    },
}

/// Relative part of the error bound [`offset_ray_origin`] moves a point by.
///
/// pbrt-v4 (§6.8) carries a per-point rounding-error box and offsets by it. We
/// do not carry one; instead every hit point is first put back onto its
/// surface (analytic: projected onto the plane / cylinder / sphere; mesh: the
/// barycentric combination of the triangle's vertices, error ≲ 7 ε |p|,
/// Woop et al. 2013), and the offset uses a bound far above that:
/// δ = OFFSET_REL · max_i |p_i| + OFFSET_ABS_MM along the normal. With
/// f64 (ε ≈ 1.1e-16) this leaves a margin of about 10⁵ over the rounding of the
/// intersection code, while 1e-10 relative of a 1 mm part (0.1 pm) is far
/// below every physical length of the scene (the 5 µm gap, the wavelength).
pub const OFFSET_REL: f64 = 1e-10;
/// Absolute part of the offset bound, mm (for points near the origin).
pub const OFFSET_ABS_MM: f64 = 1e-12;

/// Relative part of the exit tolerance τ (see [`Body::intersect`]): a face
/// the ray leaves through at t ∈ [−τ, 0] counts as an exit at t = 0.
/// τ = EXIT_TOL_REL · max|o_i| + EXIT_TOL_ABS_MM, a thousandth of the offset.
pub const EXIT_TOL_REL: f64 = 1e-13;
/// Absolute part of the exit tolerance, mm.
pub const EXIT_TOL_ABS_MM: f64 = 1e-15;

/// τ for a ray origin.
pub fn exit_tolerance(origin: DVec3) -> f64 {
    EXIT_TOL_REL * origin.abs().max_element() + EXIT_TOL_ABS_MM
}

/// Moves a surface point `p` with unit normal `n` (either orientation) off
/// the surface, to the side that `dir` goes (after pbrt-v4 `OffsetRayOrigin`):
/// by δ = OFFSET_REL · max_i |p_i| + OFFSET_ABS_MM along ±n, then each
/// coordinate one ulp further away. A ray from the returned origin in `dir`
/// does not hit the surface it left (for a convex body; for a user mesh, not
/// the face it left) and [`Body::intersect`] needs no t_min.
///
/// δ scales with the largest coordinate, not with the coordinates along the
/// normal alone: [`Body::intersect`] counts a face within the exit tolerance
/// τ = [`exit_tolerance`] (also scaled by the largest coordinate) of the
/// origin as left at t = 0, so δ must exceed τ wherever the point lies. With
/// a per-axis bound Σ |n_i| |p_i|, a point on the 5 µm-high bottom face of a
/// 100 mm box at x = 25 mm moved by 1e-12 mm while τ there is 2.5e-12 mm: the
/// ray that had just left the face was told it was leaving again, forever.
pub fn offset_ray_origin(p: DVec3, n: DVec3, dir: DVec3) -> DVec3 {
    let d = p.abs().max_element() * OFFSET_REL + OFFSET_ABS_MM;
    let mut offset = n * d;
    if dir.dot(n) < 0.0 {
        offset = -offset;
    }
    let mut po = p + offset;
    for i in 0..3 {
        if offset[i] > 0.0 {
            po[i] = po[i].next_up();
        } else if offset[i] < 0.0 {
            po[i] = po[i].next_down();
        }
    }
    po
}

#[derive(Debug, Clone)]
enum BodyKind {
    Analytic(Cap),
    Mesh(Arc<MeshBody>),
}

#[derive(Debug)]
struct MeshBody {
    bvh: bvh::Bvh,
    top_half_extent_mm: [f64; 2],
}

/// Direction of the ray [`Body::contains`] casts for a mesh (not parallel to
/// any face of our meshes).
const CONTAINS_DIR: DVec3 = DVec3::new(
    0.267_261_241_912_424_4,
    0.534_522_483_824_848_8,
    0.801_783_725_737_273_2,
);

/// A closed body the transport moves photons in and out of: the cap, either
/// an exact analytic shape or a closed triangle mesh in a BVH.
///
/// `intersect` returns the nearest boundary crossing in either direction
/// (entering or leaving: compare `ray.dir` with `hit.normal`, which always
/// points out of the body). Start rays that leave a surface from
/// [`offset_ray_origin`]; there is no t_min.
#[derive(Debug, Clone)]
pub struct Body {
    kind: BodyKind,
}

impl Body {
    /// The exact analytic cap.
    pub fn analytic(cap: Cap) -> Result<Body, GeometryError> {
        let cap = Cap::new(cap.shape, cap.gap_mm)?;
        Ok(Body {
            kind: BodyKind::Analytic(cap),
        })
    }

    /// The cap as a closed triangle mesh in a BVH. The mesh must pass
    /// [`TaggedMesh::check_closed_oriented`] and hold cap faces only (tags
    /// `CapTop`, `CapSide`, `CapBottom` or `Surface`).
    pub fn from_mesh(mesh: &TaggedMesh) -> Result<Body, GeometryError> {
        mesh.check_closed_oriented()?;
        if let Some(t) = mesh.tags.iter().find(|t| !t.is_cap()) {
            return Err(GeometryError::InvalidMesh(format!(
                "a cap body holds cap faces only, found a face tagged `{}`",
                t.name()
            )));
        }
        let top: Vec<DVec3> = mesh
            .triangles
            .iter()
            .zip(&mesh.tags)
            .filter(|(_, t)| **t == SurfaceTag::CapTop)
            .flat_map(|(tri, _)| tri.map(|i| mesh.vertices[i as usize]))
            .collect();
        let pts: &[DVec3] = if top.is_empty() { &mesh.vertices } else { &top };
        let ext = pts.iter().fold([0.0f64; 2], |e, p| {
            [e[0].max(p.x.abs()), e[1].max(p.y.abs())]
        });
        let bvh = bvh::Bvh::build(&mesh.vertices, &mesh.triangles, &mesh.tags);
        Ok(Body {
            kind: BodyKind::Mesh(Arc::new(MeshBody {
                bvh,
                top_half_extent_mm: ext,
            })),
        })
    }

    /// The analytic cap, if this body is one.
    pub fn as_analytic(&self) -> Option<&Cap> {
        match &self.kind {
            BodyKind::Analytic(c) => Some(c),
            BodyKind::Mesh(_) => None,
        }
    }

    /// Number of triangles (0 for an analytic body).
    pub fn triangle_count(&self) -> usize {
        match &self.kind {
            BodyKind::Analytic(_) => 0,
            BodyKind::Mesh(m) => m.bvh.triangle_count(),
        }
    }

    /// Nearest intersection with t in (0, t_max], or None.
    ///
    /// One exception keeps photons from slipping out at edges: when the
    /// origin lies on the boundary (within the rounding tolerance
    /// τ = [`exit_tolerance`], ~1e-13 relative) and the ray *leaves* the body
    /// through it, that exit is returned with t = 0. This happens after
    /// [`offset_ray_origin`] moved a point off one face at an edge and left it
    /// on the plane of the neighbouring face. Entries are never returned at
    /// t ≤ 0, so a ray started outside by `offset_ray_origin` never re-hits
    /// the face it left. A transport must always restart from
    /// `offset_ray_origin` (or an interior point), never from `hit.point`.
    pub fn intersect(&self, ray: &Ray, t_max: f64) -> Option<Hit> {
        match &self.kind {
            BodyKind::Analytic(cap) => {
                let iv = cap.interval(ray.origin, ray.dir)?;
                let (t, tag, face) = if iv.t_in > 0.0 {
                    (iv.t_in, iv.tag_in, iv.face_in)
                } else if iv.t_out >= -exit_tolerance(ray.origin) {
                    (iv.t_out.max(0.0), iv.tag_out, iv.face_out)
                } else {
                    return None;
                };
                if t > t_max || !t.is_finite() {
                    return None;
                }
                let (point, normal) = cap.surface_point(ray.origin + ray.dir * t, face);
                Some(Hit {
                    t,
                    point,
                    normal,
                    tag,
                })
            }
            BodyKind::Mesh(m) => {
                let h = m
                    .bvh
                    .intersect(ray.origin, ray.dir, t_max, exit_tolerance(ray.origin))?;
                Some(Hit {
                    t: h.t,
                    point: h.point,
                    normal: h.normal,
                    tag: h.tag,
                })
            }
        }
    }

    /// Whether a point is inside the body (boundary included).
    pub fn contains(&self, p: DVec3) -> bool {
        match &self.kind {
            BodyKind::Analytic(cap) => cap.contains(p),
            // Closed, outward mesh: inside iff the nearest face along a fixed
            // ray is seen from its back.
            BodyKind::Mesh(m) => m
                .bvh
                .intersect(p, CONTAINS_DIR, f64::INFINITY, 0.0)
                .is_some_and(|h| h.normal.dot(CONTAINS_DIR) > 0.0),
        }
    }

    /// Axis-aligned bounds (min, max), mm.
    pub fn bounds(&self) -> (DVec3, DVec3) {
        match &self.kind {
            BodyKind::Analytic(cap) => cap.bounds(),
            BodyKind::Mesh(m) => m.bvh.bounds(),
        }
    }

    /// Half extents in x and y of the cap's top face (centred on the axis),
    /// mm: the image tally's field.
    pub fn top_half_extent_mm(&self) -> [f64; 2] {
        match &self.kind {
            BodyKind::Analytic(cap) => cap.top_half_extent_mm(),
            BodyKind::Mesh(m) => m.top_half_extent_mm,
        }
    }
}
