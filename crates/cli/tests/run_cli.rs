//! `stokes run`: every stage into one directory, on a tiny bulk-phosphor
//! scene written here (a few thousand photons, well under a second).

use std::path::Path;
mod common;

use common::{stokes, TINY};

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
