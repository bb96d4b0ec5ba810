//! The PLY writer of the mesh stage: our contract (see [`super`]'s
//! `# Format`), binary little-endian or ASCII.

use super::analytic::analytic_words;
use super::{PlyEncoding, SceneMeshes, BODY_CAP, BODY_CUP, BODY_DIE, FORMAT_VERSION};
use crate::mesh::TaggedMesh;
use crate::shape::Cap;
use crate::SurfaceTag;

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
    write_bodies(
        cap,
        die,
        None,
        analytic_cap,
        scene_geometry,
        encoding,
        generator,
    )
}

/// Writes every mesh of a scene: the cap (body 0), the die (body 1) and
/// the reflector cup (body 2), with the `comment analytic_cap` and `comment
/// scene_geometry` lines the [`SceneMeshes`] hold (its warnings are not
/// written).
pub fn write_scene_ply(meshes: &SceneMeshes, encoding: PlyEncoding, generator: &str) -> Vec<u8> {
    write_bodies(
        &meshes.cap,
        meshes.die.as_ref(),
        meshes.cup.as_ref(),
        meshes.analytic_cap.as_ref(),
        meshes.scene_geometry.as_deref(),
        encoding,
        generator,
    )
}

fn write_bodies(
    cap: &TaggedMesh,
    die: Option<&TaggedMesh>,
    cup: Option<&TaggedMesh>,
    analytic_cap: Option<&Cap>,
    scene_geometry: Option<&str>,
    encoding: PlyEncoding,
    generator: &str,
) -> Vec<u8> {
    let bodies: Vec<(&TaggedMesh, u8)> = std::iter::once((cap, BODY_CAP))
        .chain(die.map(|d| (d, BODY_DIE)))
        .chain(cup.map(|c| (c, BODY_CUP)))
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
    h += &format!(
        "comment body {BODY_CAP} cap\ncomment body {BODY_DIE} die\ncomment body {BODY_CUP} cup\n"
    );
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
