//! PLY reading and writing — the geometry crate's only I/O-ish module: bytes
//! in, bytes out (no paths; the caller names the source for messages).
//! The reader is `read` ([`read_scene_meshes`]), the writer `write`
//! ([`write_scene_meshes`] and its variants), and the `comment analytic_cap`
//! line both ways `analytic`; this file holds the contract and its types.
//!
//! # Format
//! The mesh stage (`stokes mesh`, or `pipelines/mesh_trimesh.py`) writes one
//! PLY file holding the closed cap mesh, when the scene has a die the
//! closed die mesh, and when it has a `[reflector]` the cup's open surface:
//!
//! ```text
//! ply
//! format binary_little_endian 1.0        (or: format ascii 1.0)
//! comment stokes-mesh 1                  (this contract, version 1)
//! comment generator <program and version>
//! comment units mm
//! comment tag 0 cap_top                  (one line per tag value, see below)
//! …
//! comment body 0 cap
//! comment body 1 die
//! comment body 2 cup
//! comment analytic_cap cylinder radius_mm=1.25 height_mm=0.25 gap_mm=0.005
//! comment scene_geometry cap.shape=cylinder cap.radius_mm=1.25 …
//! element vertex <N>
//! property double x
//! property double y
//! property double z
//! element face <M>
//! property list uchar uint vertex_indices
//! property uchar tag
//! property uchar body
//! end_header
//! <vertex data: x y z, little-endian f64>
//! <face data: count (u8 = 3), 3 × u32 indices, tag (u8), body (u8)>
//! ```
//!
//! - Tags (the numeric value of [`SurfaceTag`]): 0 `cap_top`, 1 `cap_side`,
//!   2 `cap_bottom`, 3 `die_top`, 4 `die_side`, 5 `die_bottom`,
//!   6 `substrate`, 7 `surface` (an untagged user face), 8 `reflector_wall`.
//! - Body: 0 = the cap, 1 = the die (both closed volumes), 2 = the
//!   reflector cup (tags `reflector_wall` and `substrate`). Cap and die
//!   faces are counter-clockwise seen from outside (outward normals,
//!   right-hand rule), and each of the two is closed on its own; every
//!   vertex is shared by its faces (no duplicates).
//! - Body 2, the cup, is an **open surface, not a volume**: the conical
//!   wall from z = 0 to the rim and the floor z = 0 from the wall's foot in
//!   to the die's footprint, every face pointing *into* the cup (towards the
//!   light: the wall's normals point to the axis, the floor's up). Closed by
//!   its two boundary loops (the opening disk at the rim, the die's
//!   footprint) it bounds the cup's interior
//!   ([`TaggedMesh::check_cup_surface`]). Files without body 2 (written
//!   before it existed, or for a scene without a cup) read as before.
//! - Coordinates in mm, z up, die top at z = 0, cap bottom at z = gap.
//! - `comment analytic_cap` (optional) says the cap mesh is a faceted
//!   rendering of an exact shape: `cylinder radius_mm=R height_mm=H
//!   gap_mm=G`, `dome radius_mm=A height_mm=H gap_mm=G` or `box
//!   size_mm=X,Y,Z gap_mm=G` (numbers in any float syntax). A reader may then
//!   intersect the exact shape ([`SceneMeshes::cap_body`]); the comment is
//!   refused if the mesh does not fit it ([`check_mesh_fits_cap`]: a vertex
//!   outside the shape, another z range, or a volume ratio outside [0.5, 1]).
//! - `comment scene_geometry` (written by the mesh stage; `stokes trace`
//!   requires it) records the scene keys the meshes were made from, as
//!   space-separated `KEY=VALUE` words: `cap.shape`, the shape's
//!   `cap.radius_mm`, `cap.height_mm` or `cap.size_mm` (`X,Y,Z`),
//!   `cap.gap_mm`, `cap.file_sha256` (SHA-256 of a user's `cap.file`, hex),
//!   `cap.segments` and `cap.rings` (the resolution used), then
//!   `die=none`, or `die.size_mm` (`W,D`) and `die.thickness_mm`, then for
//!   a scene with a `[reflector]` `reflector.bottom_radius_mm`,
//!   `reflector.top_radius_mm` and `reflector.height_mm`. Numbers
//!   in any float syntax that reads back exactly (Rust `{}`, Python
//!   `repr`). `trace` compares them with its scene and refuses a mesh of
//!   another scene, naming the key; this module only carries the text.
//!
//! Reading is lenient about the encoding and strict about the geometry. It
//! accepts `ascii`, `binary_little_endian` and `binary_big_endian`, any
//! scalar type for x, y, z, `tag` and `body` (`uchar`, `int`, …), face lists
//! named `vertex_indices` or `vertex_index` of any integer type, polygons
//! (fan-triangulated: convex polygons only), and other elements and
//! properties (skipped). `comment tag <value> <name>` lines map a file's tag
//! values by name; without them values are ours. Without a `body` property,
//! faces with die tags are the die, faces with cup tags (`reflector_wall`,
//! `substrate`) the cup, and all others the cap. Without a `tag`
//! property every face is `surface` and a warning is returned. The cap and
//! the die must then pass [`TaggedMesh::check_closed_oriented`], the cup
//! [`TaggedMesh::check_cup_surface`].
//!
//! [`SurfaceTag`]: crate::SurfaceTag

mod analytic;
mod read;
#[cfg(test)]
mod tests;
mod write;

use glam::DVec3;

use crate::cone::Cup;
use crate::mesh::TaggedMesh;
use crate::shape::Cap;
use crate::{Body, GeometryError, SurfaceTag};

pub use read::read_scene_meshes;
pub use write::{
    write_scene_meshes, write_scene_meshes_stamped, write_scene_meshes_with, write_scene_ply,
};

/// Body value of the cap in the `body` face property.
pub const BODY_CAP: u8 = 0;
/// Body value of the die in the `body` face property.
pub const BODY_DIE: u8 = 1;
/// Body value of the reflector cup (an open surface) in the `body` face property.
pub const BODY_CUP: u8 = 2;
/// Version of the contract above (`comment stokes-mesh 1`).
pub const FORMAT_VERSION: u32 = 1;

/// Encoding of a written PLY file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PlyEncoding {
    /// `format binary_little_endian 1.0` (the default).
    #[default]
    BinaryLittleEndian,
    /// `format ascii 1.0`.
    Ascii,
}

/// The meshes of one scene, read from a PLY file.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneMeshes {
    /// The cap mesh: faces of body [`BODY_CAP`] (without a `body` property, every face not tagged
    /// as die).
    pub cap: TaggedMesh,
    /// The die mesh, if the file has one: faces of body [`BODY_DIE`] (or die-tagged faces).
    pub die: Option<TaggedMesh>,
    /// The reflector cup's open surface (wall and floor, faces into the
    /// cup), if the file has one: faces of body [`BODY_CUP`] (or cup-tagged faces).
    pub cup: Option<TaggedMesh>,
    /// The exact cap shape the mesh renders (`comment analytic_cap`), if
    /// the file declares one.
    pub analytic_cap: Option<Cap>,
    /// The words of the `comment scene_geometry` line, if any (see the
    /// module doc).
    pub scene_geometry: Option<String>,
    /// Things the caller should tell the user (e.g. an untagged mesh).
    pub warnings: Vec<String>,
}

impl SceneMeshes {
    /// The cap body for tracing: the exact shape when the file declares one
    /// (`comment analytic_cap`), else the mesh in a BVH.
    pub fn cap_body(&self) -> Result<Body, GeometryError> {
        match &self.analytic_cap {
            Some(c) => Body::analytic(*c),
            None => Body::from_mesh(&self.cap),
        }
    }
}

/// Whether a closed cap mesh is a faceted rendering of the exact shape
/// `cap`: no vertex outside it (beyond 1e-9 of its size), the same lowest
/// and highest z, and a volume ratio in [0.5, 1] (an inscribed mesh).
pub fn check_mesh_fits_cap(mesh: &TaggedMesh, cap: &Cap) -> Result<(), String> {
    let (alo, ahi) = cap.bounds();
    let tol = 1e-9 * (ahi - alo).max_element();
    let (worst, out) = mesh.vertices.iter().map(|v| (cap.outside_by(*v), *v)).fold(
        (f64::NEG_INFINITY, DVec3::ZERO),
        |b, x| if x.0 > b.0 { x } else { b },
    );
    if worst > tol {
        return Err(format!(
            "vertex {out:?} lies {worst:e} mm outside the shape"
        ));
    }
    let (lo, hi) = mesh.bounds();
    if (lo.z - alo.z).abs() > tol || (hi.z - ahi.z).abs() > tol {
        return Err(format!(
            "the mesh spans z = {}..{} mm, the shape z = {}..{} mm",
            lo.z, hi.z, alo.z, ahi.z
        ));
    }
    let v = mesh.volume() / cap.volume_mm3();
    if !(0.5..=1.0 + 1e-9).contains(&v) {
        return Err(format!(
            "the volume ratio {v:.6} is not in [0.5, 1] (an inscribed mesh)"
        ));
    }
    Ok(())
}

/// Whether a cup surface (body 2) renders the reflector `cup`: its
/// `reflector_wall` vertices on the cone (radius at their height within
/// 1e-9 of the cup's size) spanning z = 0 to the rim (an inscribed
/// polygon's vertices lie on the circles), and its floor (`substrate`) at z = 0 within the foot.
pub fn check_mesh_fits_cup(mesh: &TaggedMesh, cup: &Cup) -> Result<(), String> {
    let scale = cup
        .top_radius_mm
        .max(cup.bottom_radius_mm)
        .max(cup.height_mm);
    let tol = 1e-9 * scale;
    let wall = mesh.filter_tags(|t| t == SurfaceTag::ReflectorWall);
    if wall.triangles.is_empty() {
        return Err("it has no `reflector_wall` faces".into());
    }
    let rho = |v: &DVec3| (v.x * v.x + v.y * v.y).sqrt();
    for v in &wall.vertices {
        let off = rho(v) - cup.radius_at(v.z);
        if v.z < -tol || v.z > cup.height_mm + tol || off.abs() > tol {
            return Err(format!(
                "its wall vertex ({}, {}, {}) mm is not on the reflector's cone (radius {} mm at z = {} mm, \
                 z = 0 … {} mm)",
                v.x,
                v.y,
                v.z,
                cup.radius_at(v.z.clamp(0.0, cup.height_mm)),
                v.z,
                cup.height_mm
            ));
        }
    }
    let (lo, hi) = wall.bounds();
    if lo.z.abs() > tol || (hi.z - cup.height_mm).abs() > tol {
        return Err(format!(
            "its wall spans z = {} … {} mm, the reflector z = 0 … {} mm",
            lo.z, hi.z, cup.height_mm
        ));
    }
    for v in &mesh.filter_tags(|t| t == SurfaceTag::Substrate).vertices {
        if v.z.abs() > tol || rho(v) > cup.bottom_radius_mm + tol {
            return Err(format!(
                "its floor vertex ({}, {}, {}) mm is not on the floor z = 0 within the wall's foot \
                 (radius {} mm)",
                v.x, v.y, v.z, cup.bottom_radius_mm
            ));
        }
    }
    Ok(())
}
