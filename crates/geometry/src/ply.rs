//! PLY reading and writing — the geometry crate's only I/O-ish module: bytes
//! in, bytes out (no paths; the caller names the source for messages).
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

use std::collections::HashMap;

use crate::mesh::TaggedMesh;
use crate::shape::{Cap, CapShape};
use crate::{Body, GeometryError, SurfaceTag};
use glam::DVec3;

/// Body value of the cap in the `body` face property.
pub const BODY_CAP: u8 = 0;
/// Body value of the die in the `body` face property.
pub const BODY_DIE: u8 = 1;
/// Version of the contract above (`comment stokes-mesh 1`).
pub const FORMAT_VERSION: u32 = 1;

/// Encoding of a written PLY file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PlyEncoding {
    #[default]
    BinaryLittleEndian,
    Ascii,
}

/// The meshes of one scene, read from a PLY file.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneMeshes {
    pub cap: TaggedMesh,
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

/// Writes the cap (body 0) and the die (body 1) into one PLY file (see the
/// module doc). `generator` goes into the `comment generator` line.
pub fn write_scene_meshes(
    cap: &TaggedMesh,
    die: Option<&TaggedMesh>,
    encoding: PlyEncoding,
    generator: &str,
) -> Vec<u8> {
    write_scene_meshes_with(cap, die, None, encoding, generator)
}

/// [`write_scene_meshes`] with an optional `comment analytic_cap` line.
pub fn write_scene_meshes_with(
    cap: &TaggedMesh,
    die: Option<&TaggedMesh>,
    analytic_cap: Option<&Cap>,
    encoding: PlyEncoding,
    generator: &str,
) -> Vec<u8> {
    write_scene_meshes_stamped(cap, die, analytic_cap, None, encoding, generator)
}

/// [`write_scene_meshes_with`] plus the `comment scene_geometry` line
/// (`scene_geometry`: its `KEY=VALUE` words; line breaks become spaces).
pub fn write_scene_meshes_stamped(
    cap: &TaggedMesh,
    die: Option<&TaggedMesh>,
    analytic_cap: Option<&Cap>,
    scene_geometry: Option<&str>,
    encoding: PlyEncoding,
    generator: &str,
) -> Vec<u8> {
    let bodies: Vec<(&TaggedMesh, u8)> = std::iter::once((cap, BODY_CAP))
        .chain(die.map(|d| (d, BODY_DIE)))
        .collect();
    let nv: usize = bodies.iter().map(|(m, _)| m.vertices.len()).sum();
    let nf: usize = bodies.iter().map(|(m, _)| m.triangles.len()).sum();
    let mut out = Vec::with_capacity(256 + nv * 24 + nf * 15);
    let fmt = match encoding {
        PlyEncoding::BinaryLittleEndian => "binary_little_endian",
        PlyEncoding::Ascii => "ascii",
    };
    let mut h = format!(
        "ply\nformat {fmt} 1.0\ncomment stokes-mesh {FORMAT_VERSION}\ncomment generator {}\ncomment units mm\n",
        generator.replace('\n', " ")
    );
    for t in SurfaceTag::ALL {
        h += &format!("comment tag {} {}\n", t.value(), t.name());
    }
    h += &format!("comment body {BODY_CAP} cap\ncomment body {BODY_DIE} die\n");
    if let Some(c) = analytic_cap {
        h += &format!("comment analytic_cap {}\n", analytic_words(c));
    }
    if let Some(g) = scene_geometry {
        h += &format!("comment scene_geometry {}\n", g.replace(['\n', '\r'], " "));
    }
    h += &format!(
        "element vertex {nv}\n\
         property double x\nproperty double y\nproperty double z\nelement face {nf}\n\
         property list uchar uint vertex_indices\nproperty uchar tag\nproperty uchar body\nend_header\n"
    );
    out.extend_from_slice(h.as_bytes());
    match encoding {
        PlyEncoding::BinaryLittleEndian => {
            for (m, _) in &bodies {
                for v in &m.vertices {
                    for c in [v.x, v.y, v.z] {
                        out.extend_from_slice(&c.to_le_bytes());
                    }
                }
            }
            let mut base = 0u32;
            for (m, body) in &bodies {
                for (t, tag) in m.triangles.iter().zip(&m.tags) {
                    out.push(3);
                    for i in t {
                        out.extend_from_slice(&(i + base).to_le_bytes());
                    }
                    out.push(tag.value());
                    out.push(*body);
                }
                base += m.vertices.len() as u32;
            }
        }
        PlyEncoding::Ascii => {
            use std::fmt::Write;
            let mut s = String::new();
            for (m, _) in &bodies {
                for v in &m.vertices {
                    // `{}` prints the shortest string that reads back exactly.
                    let _ = writeln!(s, "{} {} {}", v.x, v.y, v.z);
                }
            }
            let mut base = 0u32;
            for (m, body) in &bodies {
                for (t, tag) in m.triangles.iter().zip(&m.tags) {
                    let _ = writeln!(
                        s,
                        "3 {} {} {} {} {}",
                        t[0] + base,
                        t[1] + base,
                        t[2] + base,
                        tag.value(),
                        body
                    );
                }
                base += m.vertices.len() as u32;
            }
            out.extend_from_slice(s.as_bytes());
        }
    }
    out
}

/// `cylinder radius_mm=… height_mm=… gap_mm=…` etc. (`{}` prints the
/// shortest string that reads back exactly).
fn analytic_words(c: &Cap) -> String {
    match c.shape {
        CapShape::Cylinder {
            radius_mm,
            height_mm,
        } => {
            format!(
                "cylinder radius_mm={radius_mm} height_mm={height_mm} gap_mm={}",
                c.gap_mm
            )
        }
        CapShape::Dome {
            radius_mm,
            height_mm,
        } => {
            format!(
                "dome radius_mm={radius_mm} height_mm={height_mm} gap_mm={}",
                c.gap_mm
            )
        }
        CapShape::Box { size_mm: [x, y, z] } => {
            format!("box size_mm={x},{y},{z} gap_mm={}", c.gap_mm)
        }
    }
}

fn parse_analytic(words: &[&str], lno: usize) -> Result<Cap, String> {
    let bad = |m: String| format!("line {lno}: `comment analytic_cap`: {m}");
    let mut kv: HashMap<&str, &str> = HashMap::new();
    for w in words.iter().skip(1) {
        let (k, v) = w
            .split_once('=')
            .ok_or_else(|| bad(format!("expected KEY=VALUE, got `{w}`")))?;
        kv.insert(k, v);
    }
    let num = |k: &str| -> Result<f64, String> {
        let v = kv.get(k).ok_or_else(|| bad(format!("missing `{k}=`")))?;
        v.parse::<f64>()
            .map_err(|_| bad(format!("`{k}={v}` is not a number")))
    };
    let shape = match words.first().copied() {
        Some("cylinder") => CapShape::Cylinder {
            radius_mm: num("radius_mm")?,
            height_mm: num("height_mm")?,
        },
        Some("dome") => CapShape::Dome {
            radius_mm: num("radius_mm")?,
            height_mm: num("height_mm")?,
        },
        Some("box") => {
            let v = kv
                .get("size_mm")
                .ok_or_else(|| bad("missing `size_mm=X,Y,Z`".into()))?;
            let p: Vec<f64> = v
                .split(',')
                .map(|x| x.parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|_| bad(format!("`size_mm={v}` is not X,Y,Z")))?;
            if p.len() != 3 {
                return Err(bad(format!("`size_mm={v}` is not X,Y,Z")));
            }
            CapShape::Box {
                size_mm: [p[0], p[1], p[2]],
            }
        }
        other => {
            return Err(bad(format!(
                "unknown shape {other:?} (cylinder | dome | box)"
            )))
        }
    };
    Cap::new(shape, num("gap_mm")?).map_err(|e| bad(e.to_string()))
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

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(s: &str) -> Option<Scalar> {
        Some(match s {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }
    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }
}

#[derive(Debug, Clone)]
struct Property {
    name: String,
    /// Some(count type) for a list property.
    list: Option<Scalar>,
    ty: Scalar,
}

#[derive(Debug, Clone)]
struct Element {
    name: String,
    count: usize,
    props: Vec<Property>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Encoding {
    Ascii,
    Le,
    Be,
}

/// Reads the data section value by value.
struct Data<'a> {
    bytes: &'a [u8],
    pos: usize,
    enc: Encoding,
    /// ASCII: the current line number (1-based, in the whole file).
    line: usize,
    tokens: std::vec::IntoIter<&'a str>,
}

impl<'a> Data<'a> {
    fn next_line(&mut self) -> Result<(), String> {
        loop {
            if self.pos >= self.bytes.len() {
                return Err("the file ends early (truncated data)".into());
            }
            let rest = &self.bytes[self.pos..];
            let end = rest.iter().position(|b| *b == b'\n').unwrap_or(rest.len());
            let line = std::str::from_utf8(&rest[..end])
                .map_err(|_| format!("line {}: not text", self.line + 1))?;
            self.pos += (end + 1).min(rest.len());
            self.line += 1;
            let toks: Vec<&'a str> = line.split_ascii_whitespace().collect();
            if !toks.is_empty() {
                self.tokens = toks.into_iter();
                return Ok(());
            }
        }
    }

    /// Ends an ASCII element line: no values may be left on it.
    fn end_record(&mut self) -> Result<(), String> {
        if self.enc == Encoding::Ascii {
            if let Some(t) = self.tokens.next() {
                return Err(format!("line {}: unexpected extra value `{t}`", self.line));
            }
        }
        Ok(())
    }

    fn value(&mut self, ty: Scalar) -> Result<f64, String> {
        match self.enc {
            Encoding::Ascii => {
                let tok = match self.tokens.next() {
                    Some(t) => t,
                    None => {
                        return Err(format!(
                            "line {}: too few values for its element",
                            self.line
                        ))
                    }
                };
                let v: f64 = tok
                    .parse()
                    .map_err(|_| format!("line {}: `{tok}` is not a number", self.line))?;
                if !matches!(ty, Scalar::F32 | Scalar::F64) && v.fract() != 0.0 {
                    return Err(format!("line {}: `{tok}` should be an integer", self.line));
                }
                Ok(v)
            }
            Encoding::Le | Encoding::Be => {
                let n = ty.size();
                if self.pos + n > self.bytes.len() {
                    return Err(format!(
                        "the binary data is truncated: the file ends at byte {} inside a value",
                        self.bytes.len()
                    ));
                }
                let mut b = [0u8; 8];
                b[..n].copy_from_slice(&self.bytes[self.pos..self.pos + n]);
                if self.enc == Encoding::Be {
                    b[..n].reverse();
                }
                self.pos += n;
                Ok(match ty {
                    Scalar::I8 => b[0] as i8 as f64,
                    Scalar::U8 => b[0] as f64,
                    Scalar::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
                    Scalar::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
                    Scalar::I32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
                    Scalar::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
                    Scalar::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
                    Scalar::F64 => f64::from_le_bytes(b),
                })
            }
        }
    }
}

/// Reads a scene PLY (ours or a user's); see the module doc. `source_name`
/// (usually the path) starts every error message.
pub fn read_scene_meshes(bytes: &[u8], source_name: &str) -> Result<SceneMeshes, GeometryError> {
    read_inner(bytes).map_err(|message| GeometryError::Ply {
        source_name: source_name.to_string(),
        message,
    })
}

fn read_inner(bytes: &[u8]) -> Result<SceneMeshes, String> {
    if !(bytes.starts_with(b"ply\n") || bytes.starts_with(b"ply\r\n")) {
        return Err("not a PLY file (it does not start with the line `ply`)".into());
    }
    // Header.
    let end_marker = b"end_header";
    let header_end = bytes
        .windows(end_marker.len())
        .position(|w| w == end_marker)
        .ok_or("the PLY header has no `end_header` line (truncated or not a PLY file)")?;
    let mut data_start = header_end + end_marker.len();
    if bytes.get(data_start) == Some(&b'\r') {
        data_start += 1;
    }
    if bytes.get(data_start) == Some(&b'\n') {
        data_start += 1;
    }
    let header =
        std::str::from_utf8(&bytes[..header_end]).map_err(|_| "the PLY header is not text")?;
    let mut enc = None;
    let mut elements: Vec<Element> = Vec::new();
    let mut tag_names: HashMap<i64, SurfaceTag> = HashMap::new();
    let mut analytic_cap = None;
    let mut scene_geometry = None;
    let mut header_lines = 0usize;
    for (ln, raw) in header.lines().enumerate() {
        header_lines = ln + 1;
        let line = raw.trim();
        let w: Vec<&str> = line.split_ascii_whitespace().collect();
        let lno = ln + 1;
        match w.first().copied() {
            None | Some("ply") | Some("obj_info") => {}
            Some("comment") => {
                if w.len() >= 4 && w[1] == "tag" {
                    let v: i64 = w[2]
                        .parse()
                        .map_err(|_| format!("line {lno}: `comment tag` needs a number"))?;
                    let t = SurfaceTag::from_name(w[3]).ok_or_else(|| {
                        format!(
                            "line {lno}: unknown surface tag name `{}` (known: {})",
                            w[3],
                            SurfaceTag::ALL.map(|t| t.name()).join(", ")
                        )
                    })?;
                    tag_names.insert(v, t);
                } else if w.len() >= 2 && w[1] == "analytic_cap" {
                    analytic_cap = Some(parse_analytic(&w[2..], lno)?);
                } else if w.len() >= 2 && w[1] == "scene_geometry" {
                    scene_geometry = Some(w[2..].join(" "));
                }
            }
            Some("format") => {
                enc = Some(match w.get(1).copied() {
                    Some("ascii") => Encoding::Ascii,
                    Some("binary_little_endian") => Encoding::Le,
                    Some("binary_big_endian") => Encoding::Be,
                    other => return Err(format!("line {lno}: unknown PLY format {other:?}")),
                });
            }
            Some("element") => {
                if w.len() != 3 {
                    return Err(format!("line {lno}: expected `element NAME COUNT`"));
                }
                let count = w[2]
                    .parse()
                    .map_err(|_| format!("line {lno}: element count `{}` is not a number", w[2]))?;
                elements.push(Element {
                    name: w[1].to_string(),
                    count,
                    props: Vec::new(),
                });
            }
            Some("property") => {
                let el = elements
                    .last_mut()
                    .ok_or(format!("line {lno}: `property` before any `element`"))?;
                let bad_ty = |t: &str| format!("line {lno}: unknown property type `{t}`");
                let p = if w.get(1) == Some(&"list") {
                    if w.len() != 5 {
                        return Err(format!(
                            "line {lno}: expected `property list COUNT_TYPE ITEM_TYPE NAME`"
                        ));
                    }
                    Property {
                        name: w[4].to_string(),
                        list: Some(Scalar::parse(w[2]).ok_or_else(|| bad_ty(w[2]))?),
                        ty: Scalar::parse(w[3]).ok_or_else(|| bad_ty(w[3]))?,
                    }
                } else {
                    if w.len() != 3 {
                        return Err(format!("line {lno}: expected `property TYPE NAME`"));
                    }
                    Property {
                        name: w[2].to_string(),
                        list: None,
                        ty: Scalar::parse(w[1]).ok_or_else(|| bad_ty(w[1]))?,
                    }
                };
                el.props.push(p);
            }
            Some(other) => return Err(format!("line {lno}: unknown PLY header keyword `{other}`")),
        }
    }
    let enc = enc.ok_or("the PLY header has no `format` line")?;
    let vertex_el = elements
        .iter()
        .position(|e| e.name == "vertex")
        .ok_or("the PLY file has no `vertex` element")?;
    let face_el = elements
        .iter()
        .position(|e| e.name == "face")
        .ok_or("the PLY file has no `face` element")?;
    let vpos: Vec<usize> = ["x", "y", "z"]
        .iter()
        .map(|n| {
            elements[vertex_el]
                .props
                .iter()
                .position(|p| p.name == *n && p.list.is_none())
                .ok_or_else(|| format!("the vertex element has no scalar `{n}` property"))
        })
        .collect::<Result<_, _>>()?;
    let fprops = &elements[face_el].props;
    let idx_prop = fprops
        .iter()
        .position(|p| (p.name == "vertex_indices" || p.name == "vertex_index") && p.list.is_some())
        .ok_or("the face element has no `vertex_indices` list property")?;
    if matches!(fprops[idx_prop].ty, Scalar::F32 | Scalar::F64) {
        return Err("face vertex indices must be integers".into());
    }
    let tag_prop = fprops
        .iter()
        .position(|p| p.name == "tag" && p.list.is_none());
    let body_prop = fprops
        .iter()
        .position(|p| p.name == "body" && p.list.is_none());

    let mut data = Data {
        bytes,
        pos: data_start,
        enc,
        line: header_lines + 1,
        tokens: Vec::new().into_iter(),
    };
    let mut vertices: Vec<DVec3> = Vec::new();
    let mut tris: Vec<[u32; 3]> = Vec::new();
    let mut tags: Vec<SurfaceTag> = Vec::new();
    let mut bodies: Vec<u8> = Vec::new();
    let mut polygons = 0usize;
    for (ei, el) in elements.iter().enumerate() {
        if el.props.is_empty() && el.count > 0 {
            return Err(format!(
                "element `{}` has {} records but no properties",
                el.name, el.count
            ));
        }
        // Each record takes at least this many bytes (binary) or one line.
        let min_record: usize = match enc {
            Encoding::Ascii => 2,
            _ => el
                .props
                .iter()
                .map(|p| p.list.map_or(p.ty.size(), |c| c.size()))
                .sum(),
        };
        let left = bytes.len().saturating_sub(data.pos);
        if el.count.saturating_mul(min_record) > left {
            return Err(format!(
                "the data is truncated: the header announces {} `{}` records (at least {} bytes) \
                 but only {left} bytes are left",
                el.count,
                el.name,
                el.count.saturating_mul(min_record)
            ));
        }
        if ei == vertex_el {
            vertices.reserve(el.count);
        }
        for rec in 0..el.count {
            if enc == Encoding::Ascii {
                data.next_line()
                    .map_err(|e| format!("{} {rec} of {}: {e}", el.name, el.count))?;
            }
            let mut xyz = [0.0; 3];
            let mut face: Vec<f64> = Vec::new();
            let (mut tag_v, mut body_v) = (None, None);
            for (pi, p) in el.props.iter().enumerate() {
                let ctx = |e: String| format!("{} {rec} of {}: {e}", el.name, el.count);
                if let Some(cty) = p.list {
                    let n = data.value(cty).map_err(ctx)?;
                    if !(0.0..=1e6).contains(&n) {
                        return Err(ctx(format!("list length {n} is not valid")));
                    }
                    let mut items = Vec::with_capacity(n as usize);
                    for _ in 0..n as usize {
                        items.push(data.value(p.ty).map_err(ctx)?);
                    }
                    if ei == face_el && pi == idx_prop {
                        face = items;
                    }
                } else {
                    let v = data.value(p.ty).map_err(ctx)?;
                    if ei == vertex_el {
                        if let Some(k) = vpos.iter().position(|&q| q == pi) {
                            xyz[k] = v;
                        }
                    } else if ei == face_el {
                        if Some(pi) == tag_prop {
                            tag_v = Some(v);
                        } else if Some(pi) == body_prop {
                            body_v = Some(v);
                        }
                    }
                }
            }
            data.end_record()
                .map_err(|e| format!("{} {rec}: {e}", el.name))?;
            if ei == vertex_el {
                vertices.push(DVec3::from_array(xyz));
            } else if ei == face_el {
                if face.len() < 3 {
                    return Err(format!(
                        "face {rec} has {} vertices; a face needs at least 3",
                        face.len()
                    ));
                }
                if face.len() > 3 {
                    polygons += 1;
                }
                let tag = match tag_v {
                    None => SurfaceTag::Surface,
                    Some(v) => {
                        let t = if tag_names.is_empty() {
                            (0.0..=255.0)
                                .contains(&v)
                                .then(|| SurfaceTag::from_value(v as u8))
                                .flatten()
                        } else {
                            tag_names.get(&(v as i64)).copied()
                        };
                        t.ok_or_else(|| {
                            format!("face {rec} has tag {v}, which is not a known surface tag")
                        })?
                    }
                };
                let body = match body_v {
                    None => {
                        if tag.is_die() {
                            BODY_DIE
                        } else {
                            BODY_CAP
                        }
                    }
                    Some(v) if v == BODY_CAP as f64 => BODY_CAP,
                    Some(v) if v == BODY_DIE as f64 => BODY_DIE,
                    Some(v) => {
                        return Err(format!("face {rec} has body {v}; use 0 (cap) or 1 (die)"))
                    }
                };
                if (body == BODY_DIE) != tag.is_die() && tag != SurfaceTag::Surface {
                    return Err(format!(
                        "face {rec} is tagged `{}` but belongs to body {body}",
                        tag.name()
                    ));
                }
                if let Some(bad) = face.iter().find(|v| **v < 0.0 || **v > u32::MAX as f64) {
                    return Err(format!(
                        "face {rec} refers to vertex {bad}, which is not a valid index"
                    ));
                }
                let idx: Vec<u32> = face.iter().map(|v| *v as u32).collect();
                for k in 1..idx.len() - 1 {
                    tris.push([idx[0], idx[k], idx[k + 1]]);
                    tags.push(tag);
                    bodies.push(body);
                }
            }
        }
    }
    if enc != Encoding::Ascii && data.pos < bytes.len() {
        // Trailing bytes: tolerated only if they are whitespace.
        if bytes[data.pos..].iter().any(|b| !b.is_ascii_whitespace()) {
            return Err(format!(
                "{} bytes after the last element: the header's element counts do not match the data",
                bytes.len() - data.pos
            ));
        }
    }
    if tris.is_empty() {
        return Err("the mesh is empty (no faces)".into());
    }
    let mut warnings = Vec::new();
    if tag_prop.is_none() {
        warnings.push(format!(
            "the mesh has no per-face `tag` property: all {} faces are tagged `surface` \
             (exits are then not split into top / side / bottom)",
            tris.len()
        ));
    }
    if polygons > 0 {
        warnings.push(format!(
            "{polygons} polygon faces were split into triangles (fan; assumed convex)"
        ));
    }
    let all = TaggedMesh {
        vertices,
        triangles: tris,
        tags,
    };
    let n_used = if all
        .triangles
        .iter()
        .flatten()
        .any(|i| *i as usize >= all.vertices.len())
    {
        all.vertices.len()
    } else {
        let mut used = vec![false; all.vertices.len()];
        all.triangles
            .iter()
            .flatten()
            .for_each(|i| used[*i as usize] = true);
        used.iter().filter(|u| **u).count()
    };
    if n_used < all.vertices.len() {
        warnings.push(format!(
            "{} vertices are used by no face and were dropped",
            all.vertices.len() - n_used
        ));
    }
    // Check indices and vertices on the whole first, for messages with the
    // file's own numbers; then split by body.
    let nv = all.vertices.len();
    for (i, t) in all.triangles.iter().enumerate() {
        if let Some(k) = t.iter().find(|k| **k as usize >= nv) {
            return Err(format!(
                "face {i} refers to vertex {k}, but there are only {nv} vertices"
            ));
        }
    }
    for (i, v) in all.vertices.iter().enumerate() {
        if !v.is_finite() {
            return Err(format!(
                "vertex {i} is not finite: ({}, {}, {})",
                v.x, v.y, v.z
            ));
        }
    }
    let split = |b: u8| all.select_faces(|i, _| bodies[i] == b);
    let cap = split(BODY_CAP);
    let die = split(BODY_DIE);
    if cap.triangles.is_empty() {
        return Err("the file has no cap faces (body 0)".into());
    }
    cap.check_closed_oriented()
        .map_err(|e| format!("cap mesh: {}", strip(&e)))?;
    let die = if die.triangles.is_empty() {
        None
    } else {
        die.check_closed_oriented()
            .map_err(|e| format!("die mesh: {}", strip(&e)))?;
        Some(die)
    };
    if let Some(a) = &analytic_cap {
        check_mesh_fits_cap(&cap, a).map_err(|m| {
            format!(
                "the cap mesh does not fit its `comment analytic_cap {}`: {m}: remove the comment or re-mesh",
                analytic_words(a)
            )
        })?;
    }
    Ok(SceneMeshes {
        cap,
        die,
        analytic_cap,
        scene_geometry,
        warnings,
    })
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

fn strip(e: &GeometryError) -> String {
    match e {
        GeometryError::InvalidMesh(m) | GeometryError::InvalidShape(m) => m.clone(),
        other => other.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{mesh_cap, mesh_die, Cap, CapShape, Die, MeshResolution};

    fn scene() -> (TaggedMesh, TaggedMesh) {
        let cap = Cap::new(
            CapShape::Cylinder {
                radius_mm: 1.25,
                height_mm: 0.25,
            },
            0.005,
        )
        .unwrap();
        (
            mesh_cap(&cap, MeshResolution::new(16, 3).unwrap()).unwrap(),
            mesh_die(&Die::new([1.0, 1.0], None).unwrap()),
        )
    }

    #[test]
    fn round_trip_binary_and_ascii_is_exact() {
        let (cap, die) = scene();
        for enc in [PlyEncoding::BinaryLittleEndian, PlyEncoding::Ascii] {
            let bytes = write_scene_meshes(&cap, Some(&die), enc, "test");
            let back = read_scene_meshes(&bytes, "x.ply").unwrap();
            assert!(back.cap == cap, "cap differs after the round trip");
            assert!(
                back.die.as_ref() == Some(&die),
                "die differs after the round trip"
            );
            assert!(back.warnings.is_empty(), "{:?}", back.warnings);
        }
        let bytes = write_scene_meshes(&cap, None, PlyEncoding::BinaryLittleEndian, "test");
        let back = read_scene_meshes(&bytes, "x.ply").unwrap();
        assert_eq!((back.die, back.analytic_cap), (None, None));
        // The analytic description round-trips exactly, and a stale one is
        // refused.
        let a = Cap::new(
            CapShape::Cylinder {
                radius_mm: 1.25,
                height_mm: 0.25,
            },
            0.005,
        )
        .unwrap();
        let bytes = write_scene_meshes_with(&cap, Some(&die), Some(&a), PlyEncoding::Ascii, "t");
        let back = read_scene_meshes(&bytes, "x.ply").unwrap();
        assert_eq!(back.analytic_cap, Some(a));
        assert!(back.cap_body().unwrap().as_analytic().is_some());
        let stale = Cap::new(
            CapShape::Cylinder {
                radius_mm: 1.0,
                height_mm: 0.25,
            },
            0.005,
        )
        .unwrap();
        let bytes = write_scene_meshes_with(&cap, None, Some(&stale), PlyEncoding::Ascii, "t");
        let e = read_scene_meshes(&bytes, "x.ply").unwrap_err().to_string();
        assert!(e.contains("does not fit"), "{e}");
    }

    #[test]
    fn untagged_polygon_mesh_reads_with_warnings() {
        // A unit cube as 6 quads, ASCII, float vertices, no tags.
        let text = "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\n\
                    element face 6\nproperty list uchar int vertex_index\nend_header\n\
                    0 0 0\n1 0 0\n0 1 0\n1 1 0\n0 0 1\n1 0 1\n0 1 1\n1 1 1\n\
                    4 4 5 7 6\n4 0 2 3 1\n4 0 1 5 4\n4 2 6 7 3\n4 0 4 6 2\n4 1 3 7 5\n";
        let m = read_scene_meshes(text.as_bytes(), "cube.ply").unwrap();
        assert_eq!(m.cap.triangles.len(), 12);
        assert!(m.cap.tags.iter().all(|t| *t == SurfaceTag::Surface));
        assert!((m.cap.volume() - 1.0).abs() < 1e-15);
        assert_eq!(m.warnings.len(), 2, "{:?}", m.warnings);
        assert!(m.warnings[0].contains("tag"));
    }

    fn err(bytes: &[u8]) -> String {
        let e = read_scene_meshes(bytes, "bad.ply").unwrap_err().to_string();
        assert!(
            e.starts_with("bad.ply: "),
            "the message must name the file: {e}"
        );
        e
    }

    #[test]
    fn corrupted_files_never_panic() {
        // Every truncation point and 3000 random byte corruptions of a small
        // binary and ASCII file: an error or a valid mesh, never a panic.
        let (cap, die) = scene();
        let mut seed = 0x2545_F491_4F6C_DD1Du64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        for enc in [PlyEncoding::BinaryLittleEndian, PlyEncoding::Ascii] {
            let good = write_scene_meshes(&cap, Some(&die), enc, "t");
            for cut in (0..good.len()).step_by(7) {
                let _ = read_scene_meshes(&good[..cut], "cut.ply");
            }
            for _ in 0..3000 {
                let mut b = good.clone();
                for _ in 0..1 + next() % 4 {
                    let i = (next() % b.len() as u64) as usize;
                    b[i] = (next() & 0xff) as u8;
                }
                let _ = read_scene_meshes(&b, "noise.ply");
            }
        }
        let e = err(
            b"ply\nformat binary_little_endian 1.0\nelement vertex 99999999999\nproperty float x\n\
                      property float y\nproperty float z\nelement face 1\n\
                      property list uchar uint vertex_indices\nend_header\n",
        );
        assert!(e.contains("truncated"), "{e}");
    }

    #[test]
    fn bad_files_are_refused_with_file_and_defect() {
        let (cap, die) = scene();
        let good = write_scene_meshes(&cap, Some(&die), PlyEncoding::BinaryLittleEndian, "t");
        let e = err(b"solid cube\nfacet normal 0 0 1\n");
        assert!(e.starts_with("bad.ply: ") && e.contains("not a PLY"), "{e}");
        let e = err(&good[..good.len() - 7]);
        assert!(e.contains("truncated"), "{e}");
        let e = err(&good[..200]);
        assert!(e.contains("end_header"), "{e}");
        // Open: drop the last cap face.
        let mut open = cap.clone();
        open.triangles.pop();
        open.tags.pop();
        let e = err(&write_scene_meshes(
            &open,
            Some(&die),
            PlyEncoding::Ascii,
            "t",
        ));
        assert!(e.contains("cap mesh") && e.contains("not closed"), "{e}");
        let mut flipped = die.clone();
        flipped.triangles[0].swap(1, 2);
        let e = err(&write_scene_meshes(
            &cap,
            Some(&flipped),
            PlyEncoding::Ascii,
            "t",
        ));
        assert!(e.contains("die mesh") && e.contains("orientation"), "{e}");
        let mut nan = cap.clone();
        nan.vertices[5].z = f64::NAN;
        let e = err(&write_scene_meshes(
            &nan,
            None,
            PlyEncoding::BinaryLittleEndian,
            "t",
        ));
        assert!(e.contains("vertex 5 is not finite"), "{e}");
        let empty = TaggedMesh::default();
        let e = err(&write_scene_meshes(&empty, None, PlyEncoding::Ascii, "t"));
        assert!(e.contains("empty"), "{e}");
    }
}
