//! PLY reading and writing — the geometry crate's only I/O-ish module: bytes
//! in, bytes out (no paths; the caller names the source for messages).
//! The reader is `read` ([`read_scene_meshes`]), the writer `write`
//! ([`write_scene_meshes`] and its variants), and the `comment analytic_cap`
//! line both ways `analytic`; this file holds the contract and its types.
//!
//! # Format
//! The mesh stage (`stokes mesh`, or `pipelines/mesh_trimesh.py`) writes one
//! PLY file holding the closed cap mesh and, when the scene has a die, the
//! closed die mesh:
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
//!   6 `substrate`, 7 `surface` (an untagged user face).
//! - Body: 0 = the cap, 1 = the die. Faces are counter-clockwise seen from
//!   outside (outward normals, right-hand rule); every vertex is shared by its
//!   faces (no duplicates), and each body is closed on its own.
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
//!   `die=none`, or `die.size_mm` (`W,D`) and `die.thickness_mm`. Numbers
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
//! faces with die tags are the die and all others the cap. Without a `tag`
//! property every face is `surface` and a warning is returned. Each body must
//! then pass [`TaggedMesh::check_closed_oriented`].
//!
//! [`SurfaceTag`]: crate::SurfaceTag

mod analytic;
mod read;
#[cfg(test)]
mod tests;
mod write;

use glam::DVec3;

use crate::mesh::TaggedMesh;
use crate::shape::Cap;
use crate::{Body, GeometryError};

pub use read::read_scene_meshes;
pub use write::{write_scene_meshes, write_scene_meshes_stamped, write_scene_meshes_with};

/// Body value of the cap in the `body` face property.
pub const BODY_CAP: u8 = 0;
/// Body value of the die in the `body` face property.
pub const BODY_DIE: u8 = 1;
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
