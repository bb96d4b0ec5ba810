//! Unit tests of the canonical scene JSON and the optical scene.

use super::*;
use crate::scene::{load_scene, SceneArgs};

fn json(set: &[&str], conc: Option<f64>) -> String {
    let scene = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../data/scenes/white-led.toml"
    ));
    let args = SceneArgs {
        scene,
        set: set.iter().map(|s| s.to_string()).collect(),
        concentration: conc,
    };
    String::from_utf8(canonical_scene_json(&load_scene(&args).unwrap().spec)).unwrap()
}

#[test]
fn canonical_scene_leaves_out_run_and_sees_every_override() {
    let base = json(&[], None);
    assert!(!base.contains("\"run\"") && !base.contains(' '), "{base}");
    // Keys sorted at the top level: cap < die < grid < name < source < tally.
    let pos = |k: &str| base.find(&format!("\"{k}\":")).unwrap();
    assert!(pos("cap") < pos("die") && pos("die") < pos("grid") && pos("source") < pos("tally"));
    assert_eq!(
        base,
        json(&["run.photons=5", "run.seed=9", "run.mode=mono"], None)
    );
    assert_ne!(base, json(&["cap.height_mm=0.3"], None));
    assert_ne!(base, json(&[], Some(0.04)));
}

fn optical(set: &[&str], conc: Option<f64>) -> String {
    let scene = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../data/scenes/white-led.toml"
    ));
    let args = SceneArgs {
        scene,
        set: set.iter().map(|s| s.to_string()).collect(),
        concentration: conc,
    };
    optical_scene_json(&load_scene(&args).unwrap().spec)
}

#[test]
fn the_optical_scene_holds_the_optical_keys_only() {
    let base = optical(&[], None);
    assert!(
        !base.contains(' ') && !base.contains("volume_fraction"),
        "{base}"
    );
    // Not optical: volume fractions, geometry, source shape, tally, run, name.
    for set in [
        "cap.height_mm=0.3",
        "cap.gap_mm=0",
        "source.power_w=2",
        "tally.pixels=8",
        "name=x",
        "run.seed=3",
    ] {
        assert_eq!(base, optical(&[set], None), "{set}");
    }
    assert_eq!(base, optical(&[], Some(0.04)));
    // Optical: every spectrum, the grid, the particles.
    for set in [
        "cap.components.0.diameter_um=5",
        "die.reflectance=0.3",
        "source.spectrum.gaussian.peak_nm=460",
        "cap.index=1.4",
        "cap.absorption_per_mm=0.01",
        "substrate.reflectance=0.5",
        "grid.step_nm=10",
    ] {
        assert_ne!(base, optical(&[set], None), "{set}");
    }
    let a: serde_json::Value = serde_json::from_str(&base).unwrap();
    let b: serde_json::Value =
        serde_json::from_str(&optical(&["cap.index=1.4", "die.reflectance=0.3"], None)).unwrap();
    let keys: Vec<String> = json_differences(&a, &b).into_iter().map(|d| d.0).collect();
    assert_eq!(keys, ["cap.index", "die.reflectance"]);
}
