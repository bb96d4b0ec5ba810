//! Round trips of the PLY contract, users' variants and refusals.

use super::*;
use crate::{mesh_cap, mesh_die, Cap, CapShape, Die, MeshResolution, SurfaceTag};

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

#[test]
fn the_cup_round_trips_as_body_2_and_is_checked() {
    let (cap, die) = scene();
    let c = crate::Cup::new(1.25, 1.6, 0.4).unwrap();
    let cup = crate::mesh_cup(&c, Some([1.0, 1.0]), 16).unwrap();
    let meshes = SceneMeshes {
        cap: cap.clone(),
        die: Some(die.clone()),
        cup: Some(cup.clone()),
        analytic_cap: None,
        scene_geometry: None,
        warnings: Vec::new(),
    };
    for enc in [PlyEncoding::BinaryLittleEndian, PlyEncoding::Ascii] {
        let bytes = write_scene_ply(&meshes, enc, "t");
        let head = String::from_utf8_lossy(&bytes[..600]).into_owned();
        assert!(
            head.contains("comment body 2 cup") && head.contains("comment tag 8 reflector_wall")
        );
        let back = read_scene_meshes(&bytes, "x.ply").unwrap();
        assert!(
            back.cup.as_ref() == Some(&cup) && back.cap == cap && back.die == Some(die.clone())
        );
        assert!(check_mesh_fits_cup(back.cup.as_ref().unwrap(), &c).is_ok());
    }
    // Another cup is told apart, naming what differs.
    let wider = crate::Cup::new(1.3, 1.6, 0.4).unwrap();
    assert!(check_mesh_fits_cup(&cup, &wider)
        .unwrap_err()
        .contains("not on the reflector's cone"));
    let taller = crate::Cup::new(1.25, 1.6, 0.5).unwrap();
    assert!(check_mesh_fits_cup(&cup, &taller).is_err());
    // A cup with a hole in its wall, or turned outward, is refused.
    let mut holed = cup.clone();
    holed.triangles.remove(0);
    holed.tags.remove(0);
    let bytes = write_scene_ply(
        &SceneMeshes {
            cup: Some(holed),
            ..meshes.clone()
        },
        PlyEncoding::Ascii,
        "t",
    );
    let e = read_scene_meshes(&bytes, "x.ply").unwrap_err().to_string();
    assert!(
        e.contains("x.ply") && e.contains("cup mesh (body 2)"),
        "{e}"
    );
    let mut outward = cup.clone();
    outward.triangles.iter_mut().for_each(|t| t.swap(0, 1));
    let bytes = write_scene_ply(
        &SceneMeshes {
            cup: Some(outward),
            ..meshes.clone()
        },
        PlyEncoding::Ascii,
        "t",
    );
    let e = read_scene_meshes(&bytes, "x.ply").unwrap_err().to_string();
    assert!(
        e.contains("cup mesh (body 2)") && e.contains("inward"),
        "{e}"
    );
    // Without a `body` property, cup tags go to the cup.
    let text = String::from_utf8(write_scene_ply(&meshes, PlyEncoding::Ascii, "t")).unwrap();
    let text = text.replace("property uchar body\n", "");
    // Face records are `3 a b c tag body`: drop the body.
    let lines: Vec<String> = text
        .lines()
        .map(|l| {
            let w: Vec<&str> = l.split(' ').collect();
            if w.len() == 6 && w[0] == "3" {
                w[..5].join(" ")
            } else {
                l.to_string()
            }
        })
        .collect();
    let back = read_scene_meshes((lines.join("\n") + "\n").as_bytes(), "x.ply").unwrap();
    assert!(back.cup == Some(cup));
}
