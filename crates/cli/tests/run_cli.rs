//! `stokes run`: every stage into one directory, on a tiny bulk-phosphor
//! scene written here (a few thousand photons, well under a second).

use std::path::Path;
use std::process::{Command, Output};

pub const TINY: &str = r#"
name = "tiny"
[grid]
min_nm = 380
max_nm = 780
step_nm = 10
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
[[cap.components]]
kind = "bulk"
scattering_per_mm = 10.0
anisotropy = 0.5
absorption_per_mm = { gaussian = { peak_nm = 455, fwhm_nm = 60, peak = 4.0 } }
fluorescence = { emission = { gaussian = { peak_nm = 567, fwhm_nm = 120 } }, quantum_yield = 0.9 }
[tally]
pixels = 16
angle_bins = 9
[run]
photons = 20000
seed = 3
"#;

fn stokes<I: IntoIterator<Item = S>, S: AsRef<std::ffi::OsStr>>(args: I) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stokes"))
        .args(args)
        .output()
        .expect("run stokes")
}

fn metrics(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap()
}

#[test]
fn run_leaves_every_stage_output_and_matches_the_stages_run_by_hand() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("tiny.toml");
    std::fs::write(&scene, TINY).unwrap();
    let out = dir.path().join("run");
    let o = stokes([
        "run",
        scene.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--photons",
        "8000",
        "--set",
        "cap.height_mm=0.2",
        "-q",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "scene.spectra",
        "scene.ply",
        "scene.tally",
        "metrics.json",
        "spectra.csv",
        "angular.csv",
        "image.exr",
        "image.png",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let m = metrics(&out);
    assert_eq!(m["photons"], 8000);
    assert!(m["elapsed_s"].is_number(), "elapsed_s from the sidecar");
    // The same stages by hand give the same tally bytes (same seed) and the same d.
    let hand = dir.path().join("hand");
    std::fs::create_dir_all(&hand).unwrap();
    let s = scene.to_str().unwrap();
    let sp = hand.join("s.spectra");
    let ply = hand.join("s.ply");
    let tally = hand.join("s.tally");
    for args in [
        vec![
            "spectra",
            s,
            "--set",
            "cap.height_mm=0.2",
            "-o",
            sp.to_str().unwrap(),
        ],
        vec![
            "mesh",
            s,
            "--set",
            "cap.height_mm=0.2",
            "-o",
            ply.to_str().unwrap(),
        ],
        vec![
            "trace",
            s,
            "--set",
            "cap.height_mm=0.2",
            "-o",
            tally.to_str().unwrap(),
            "--spectra",
            sp.to_str().unwrap(),
            "--mesh",
            ply.to_str().unwrap(),
            "--photons",
            "8000",
            "-q",
        ],
        vec![
            "analyze",
            "-q",
            tally.to_str().unwrap(),
            "-o",
            hand.to_str().unwrap(),
        ],
    ] {
        let o = stokes(&args);
        assert!(
            o.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    assert_eq!(
        std::fs::read(out.join("scene.tally")).unwrap(),
        std::fs::read(&tally).unwrap()
    );
    assert_eq!(m["center"]["d"], metrics(&hand)["center"]["d"]);
}

#[test]
fn run_reports_a_bad_scene_and_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("bad.toml");
    std::fs::write(&scene, TINY.replace("height_mm = 0.25", "hieght_mm = 0.25")).unwrap();
    let o = stokes([
        "run",
        scene.to_str().unwrap(),
        "-o",
        dir.path().join("o").to_str().unwrap(),
        "-q",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("hieght_mm") && err.contains("stokes spectra"),
        "{err}"
    );
    assert!(!dir.path().join("o").join("metrics.json").exists());
}
