//! The PLY reader: ours and users' files (any encoding, scalar types and
//! extra elements; see [`super`]'s `# Format`), checked into closed meshes.

use std::collections::HashMap;

use glam::DVec3;

use super::analytic::{analytic_words, parse_analytic};
use super::{check_mesh_fits_cap, SceneMeshes, BODY_CAP, BODY_CUP, BODY_DIE};
use crate::mesh::TaggedMesh;
use crate::{GeometryError, SurfaceTag};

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
                // The body a tag belongs to (`surface`: the cap's, or any).
                let body_of_tag = if tag.is_die() {
                    BODY_DIE
                } else if tag.is_cup() {
                    BODY_CUP
                } else {
                    BODY_CAP
                };
                let body = match body_v {
                    None => body_of_tag,
                    Some(v) if v == BODY_CAP as f64 => BODY_CAP,
                    Some(v) if v == BODY_DIE as f64 => BODY_DIE,
                    Some(v) if v == BODY_CUP as f64 => BODY_CUP,
                    Some(v) => {
                        return Err(format!(
                            "face {rec} has body {v}; use 0 (cap), 1 (die) or 2 (cup)"
                        ))
                    }
                };
                if body != body_of_tag && tag != SurfaceTag::Surface {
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
    let cup = split(BODY_CUP);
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
    let cup = if cup.triangles.is_empty() {
        None
    } else {
        if let Some(t) = cup.tags.iter().find(|t| !t.is_cup()) {
            return Err(format!(
                "cup mesh (body 2): a face is tagged `{}`; the cup holds `reflector_wall` and `substrate` faces",
                t.name()
            ));
        }
        cup.check_cup_surface()
            .map_err(|e| format!("cup mesh (body 2): {}", strip(&e)))?;
        Some(cup)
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
        cup,
        analytic_cap,
        scene_geometry,
        warnings,
    })
}

fn strip(e: &GeometryError) -> String {
    match e {
        GeometryError::InvalidMesh(m) | GeometryError::InvalidShape(m) => m.clone(),
        other => other.to_string(),
    }
}
