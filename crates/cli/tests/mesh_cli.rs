//! End-to-end tests of `stokes mesh` in temp dirs: the written PLY reads back
//! closed with the analytic volume (within the faceting bound) and the
//! inscribed-polygon areas; `--ascii` gives the same meshes; bad user meshes
//! (`cap.shape = "mesh"`) are refused with exit 2 and a message naming the
//! file and the defect, and no output file is left behind.

use std::path::{Path, PathBuf};
use std::process::Command;

use geometry::{
    mesh_cap, mesh_die, write_scene_meshes, Cap, CapShape, Die, MeshResolution, PlyEncoding,
    SurfaceTag,
};

const SCENE: &str = r#"
name = "mesh-test"
[grid]
min_nm = 380
max_nm = 780
step_nm = 5
[source]
shape = "square"
size_mm = [1.0, 1.0]
emission = "lambertian"
spectrum = { gaussian = { peak_nm = 450, fwhm_nm = 20 } }
power_w = 1.0
[die]
size_mm = [1.0, 1.0]
reflectance = 0.6
[cap]
shape = "cylinder"
radius_mm = 1.25
height_mm = 0.25
gap_mm = 0.005
index = 1.5
"#;

fn stokes(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_stokes"))
        .args(args)
        .output()
        .expect("run stokes");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn scene_in(dir: &Path) -> PathBuf {
    let p = dir.join("scene.toml");
    std::fs::write(&p, SCENE).unwrap();
    p
}

#[test]
fn mesh_writes_a_closed_tagged_ply() {
    let dir = tempfile::tempdir().unwrap();
    let scene = scene_in(dir.path());
    let out = dir.path().join("scene.ply");
    let (code, stdout, stderr) = stokes(&[
        "mesh",
        scene.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--segments",
        "96",
        "--rings",
        "4",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("cap: ") && stdout.contains("cap_side"),
        "{stdout}"
    );
    let m = geometry::read_scene_meshes(&std::fs::read(&out).unwrap(), "scene.ply").unwrap();
    assert!(m.warnings.is_empty(), "{:?}", m.warnings);
    let (r, h, n) = (1.25f64, 0.25, 96.0);
    let polygon = n / 2.0 * r * r * (std::f64::consts::TAU / n).sin();
    assert!(
        (m.cap.volume() - polygon * h).abs() < 1e-12,
        "{}",
        m.cap.volume()
    );
    let exact = std::f64::consts::PI * r * r * h;
    // Faceting bound: deficit ≤ side area × sagitta r (1 − cos(π/N)).
    let bound = 2.0 * std::f64::consts::PI * r * h * r * (1.0 - (std::f64::consts::PI / n).cos());
    assert!(exact - m.cap.volume() > 0.0 && exact - m.cap.volume() <= bound);
    let areas = m.cap.area_by_tag();
    let tags: Vec<SurfaceTag> = areas.iter().map(|a| a.0).collect();
    assert_eq!(
        tags,
        [
            SurfaceTag::CapTop,
            SurfaceTag::CapSide,
            SurfaceTag::CapBottom
        ]
    );
    let die = m.die.expect("the scene has a die");
    assert!(
        (die.volume() - 0.1).abs() < 1e-15,
        "die 1 × 1 × 0.1 mm, got {}",
        die.volume()
    );
    assert!(die.tags.contains(&SurfaceTag::DieTop));
    // The ASCII file holds the same meshes.
    let out2 = dir.path().join("ascii.ply");
    let (code, _, stderr) = stokes(&[
        "mesh",
        scene.to_str().unwrap(),
        "-o",
        out2.to_str().unwrap(),
        "--ascii",
        "--set",
        "cap.segments=96",
        "--set",
        "cap.rings=4",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let text = std::fs::read(&out2).unwrap();
    assert!(text.starts_with(b"ply\nformat ascii 1.0\n"));
    let m2 = geometry::read_scene_meshes(&text, "ascii.ply").unwrap();
    assert!(m2.cap == m.cap, "ASCII and binary meshes differ");
}

#[test]
fn dome_and_box_scenes_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let scene = scene_in(dir.path());
    for (sets, vol) in [
        (
            vec!["cap.shape=dome", "cap.height_mm=0.5"],
            std::f64::consts::PI * 0.5 * (3.0 * 1.5625 + 0.25) / 6.0,
        ),
        (vec!["cap.shape=box", "cap.size_mm=[2.0, 1.0, 0.5]"], 1.0),
    ] {
        let out = dir.path().join("s.ply");
        let mut args = vec!["mesh", scene.to_str().unwrap(), "-o", out.to_str().unwrap()];
        for s in &sets {
            args.extend(["--set", s]);
        }
        let (code, _, stderr) = stokes(&args);
        assert_eq!(code, 0, "{sets:?}: {stderr}");
        let m = geometry::read_scene_meshes(&std::fs::read(&out).unwrap(), "s.ply").unwrap();
        // Default resolution 256 × 16: relative faceting < 1e-3 for both.
        assert!(
            (m.cap.volume() / vol - 1.0).abs() < 1e-3,
            "{sets:?}: {} vs {vol}",
            m.cap.volume()
        );
    }
}

/// Bad user meshes through `cap.shape = "mesh"`: (file bytes, defect words).
fn bad_meshes() -> Vec<(&'static str, Vec<u8>, &'static str)> {
    let cap = Cap::new(
        CapShape::Cylinder {
            radius_mm: 1.0,
            height_mm: 0.2,
        },
        0.005,
    )
    .unwrap();
    let good = mesh_cap(&cap, MeshResolution::new(12, 2).unwrap()).unwrap();
    let die = mesh_die(&Die::new([1.0, 1.0], None).unwrap());
    let enc = PlyEncoding::BinaryLittleEndian;
    let mut open = good.clone();
    open.triangles.remove(5);
    open.tags.remove(5);
    let mut flipped = good.clone();
    flipped.triangles[7].swap(0, 2);
    let mut nan = good.clone();
    nan.vertices[3].x = f64::NAN;
    let bin = write_scene_meshes(&good, Some(&die), enc, "t");
    vec![
        (
            "open.ply",
            write_scene_meshes(&open, None, PlyEncoding::Ascii, "t"),
            "not closed",
        ),
        (
            "flipped.ply",
            write_scene_meshes(&flipped, None, enc, "t"),
            "inconsistent orientation",
        ),
        (
            "nan.ply",
            write_scene_meshes(&nan, None, enc, "t"),
            "not finite",
        ),
        (
            "empty.ply",
            write_scene_meshes(&geometry::TaggedMesh::default(), None, enc, "t"),
            "empty",
        ),
        (
            "notply.ply",
            b"solid x\n  facet normal 0 0 1\nendsolid\n".to_vec(),
            "not a PLY",
        ),
        (
            "truncated.ply",
            bin[..bin.len() - 100].to_vec(),
            "truncated",
        ),
    ]
}

#[test]
fn bad_user_meshes_exit_2_naming_file_and_defect() {
    let dir = tempfile::tempdir().unwrap();
    let scene = scene_in(dir.path());
    for (name, bytes, defect) in bad_meshes() {
        let file = dir.path().join(name);
        std::fs::write(&file, &bytes).unwrap();
        let out = dir.path().join("out.ply");
        let set = format!("cap.file={}", file.display());
        let (code, _, stderr) = stokes(&[
            "mesh",
            scene.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--set",
            "cap.shape=mesh",
            "--set",
            &set,
        ]);
        assert_eq!(code, 2, "{name}: {stderr}");
        assert!(
            stderr.contains(name) && stderr.contains(defect),
            "{name}: expected `{defect}` in: {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{name}: {stderr}");
        assert!(!out.exists(), "{name}: an output file was left behind");
    }
    // Leftover temp files: none.
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.contains(".tmp")), "{names:?}");
}

#[test]
fn good_user_mesh_is_copied_and_bad_keys_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let scene = scene_in(dir.path());
    // A user cube without tags: accepted with a warning, faces `surface`.
    let cube = "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\n\
                element face 12\nproperty list uchar int vertex_indices\nend_header\n\
                -1 -1 0.01\n1 -1 0.01\n-1 1 0.01\n1 1 0.01\n-1 -1 0.5\n1 -1 0.5\n-1 1 0.5\n1 1 0.5\n\
                3 4 5 7\n3 4 7 6\n3 0 2 3\n3 0 3 1\n3 0 1 5\n3 0 5 4\n3 2 6 7\n3 2 7 3\n3 0 4 6\n3 0 6 2\n3 1 3 7\n3 1 7 5\n";
    std::fs::write(dir.path().join("cube.ply"), cube).unwrap();
    let out = dir.path().join("out.ply");
    let (code, _, stderr) = stokes(&[
        "mesh",
        scene.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--set",
        "cap.shape=mesh",
        "--set",
        "cap.file=cube.ply",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stderr.contains("warning") && stderr.contains("tag"),
        "{stderr}"
    );
    let m = geometry::read_scene_meshes(&std::fs::read(&out).unwrap(), "out.ply").unwrap();
    assert!((m.cap.volume() - 4.0 * 0.49).abs() < 1e-6);
    assert!(m.cap.tags.iter().all(|t| *t == SurfaceTag::Surface));
    // Missing key and bad resolution name the key.
    let (code, _, stderr) = stokes(&[
        "mesh",
        scene.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--set",
        "cap.shape=box",
    ]);
    assert_eq!(code, 2);
    assert!(stderr.contains("cap.size_mm"), "{stderr}");
    let (code, _, stderr) = stokes(&[
        "mesh",
        scene.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--segments",
        "2",
    ]);
    assert_eq!(code, 2);
    assert!(stderr.contains("cap.segments"), "{stderr}");
}
