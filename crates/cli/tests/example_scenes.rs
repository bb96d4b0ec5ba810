//! The example scenes of `data/scenes/examples/` (one per cap shape and per
//! component kind, listed in docs/reference.md): each runs through
//! `stokes run` with a few photons and must write complete outputs whose
//! photon books balance, and each must show what its header says it shows.

use std::path::{Path, PathBuf};

mod common;

use common::{stokes, BUCKETS};

fn examples_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/scenes/examples")
}

/// The example scene files, sorted.
fn examples() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(examples_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    v
}

fn num(m: &serde_json::Value, group: &str, key: &str) -> f64 {
    m[group][key]
        .as_f64()
        .unwrap_or_else(|| panic!("{group}.{key} is not a number: {}", m[group][key]))
}

fn run(scene: &Path, out: &Path) -> serde_json::Value {
    let o = stokes([
        "run".as_ref(),
        scene.as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
        "--photons".as_ref(),
        "2000".as_ref(),
        "--batch-photons".as_ref(),
        "100".as_ref(),
        "--threads".as_ref(),
        "1".as_ref(),
        "-q".as_ref(),
    ]);
    assert!(
        o.status.success(),
        "{}: {}",
        scene.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap()
}

/// The check that each example shows what its header says.
fn shows_what_it_says(name: &str, m: &serde_json::Value) {
    let b = |k: &str| num(m, "buckets", k);
    let fluoresce = m["events"]["fluoresce"].as_u64().unwrap();
    match name {
        // EEM rows of photon yield 1, no binder absorption: nothing is lost in the medium.
        "cylinder-particles-eem" => {
            assert!(fluoresce > 0);
            assert_eq!(b("absorbed.medium"), 0.0);
            assert_eq!(m["volume_fraction"], 0.12);
        }
        // A dome has no side face; the substrate around the die absorbs 10 %.
        "dome-particles-kasha" => {
            assert_eq!(b("exit.side"), 0.0);
            assert!(b("absorbed.substrate") > 0.0);
            assert!(fluoresce > 0);
        }
        // No particles: no volume fraction; the bulk component fluoresces.
        "box-bulk-diffuser" => {
            assert!(m["volume_fraction"].is_null());
            assert!(fluoresce > 0);
        }
        // A pure scatterer: no re-emission, no loss, the light stays blue, so
        // the top face has no CCT and no colour rendering (null, not a number).
        "mesh-frustum" => {
            assert_eq!(fluoresce, 0);
            assert_eq!(b("absorbed.medium"), 0.0);
            for k in ["cct_k", "ra", "r9", "tm30_rf", "tm30_rg"] {
                assert!(m["top"][k].is_null(), "top.{k} = {}", m["top"][k]);
            }
            assert!(b("exit.side") > 0.0);
        }
        // No [die]: nothing can be absorbed by it.
        "particles-histogram" => {
            assert_eq!(b("absorbed.die"), 0.0);
            assert!(fluoresce > 0);
        }
        // Quantum yield 0.9: a tenth of the absorbed photons become heat.
        "particles-lognormal" => {
            assert!(fluoresce > 0);
            assert!(b("absorbed.medium") > 0.0);
        }
        other => panic!("example {other} has no check here: add one"),
    }
}

#[test]
fn every_example_runs_and_balances_its_books() {
    let list = examples();
    // One per cap shape and per component kind at least.
    assert!(list.len() >= 6, "{list:?}");
    let tmp = tempfile::tempdir().unwrap();
    for scene in &list {
        let stem = scene.file_stem().unwrap().to_str().unwrap().to_string();
        let text = std::fs::read_to_string(scene).unwrap();
        assert!(
            text.starts_with("# Example:"),
            "{stem}: an example starts with a `# Example:` header saying what it shows"
        );
        let out = tmp.path().join(&stem);
        let m = run(scene, &out);
        for f in ["spectra.csv", "angular.csv", "image.exr", "image.png"] {
            assert!(out.join(f).is_file(), "{stem}: {f} missing");
        }
        assert!(m["photons"].as_u64().unwrap() >= 2000, "{stem}");
        let sum: f64 = BUCKETS.iter().map(|k| num(&m, "buckets", k)).sum();
        assert!((sum - 1.0).abs() < 1e-12, "{stem}: buckets sum to {sum}");
        for k in ["R", "G", "B", "d", "d_stderr"] {
            num(&m, "center", k);
        }
        for k in ["x", "y", "radiant_w", "luminous_lm"] {
            num(&m, "top", k);
        }
        if m["top"]["cct_k"].is_number() {
            for k in ["ra", "ra_stderr", "r9", "tm30_rf", "tm30_rg"] {
                num(&m, "top", k);
            }
        }
        shows_what_it_says(&stem, &m);
    }
}

/// Every data file beside the examples is used by one of them.
#[test]
fn every_file_in_the_examples_directory_is_used() {
    let scenes: String = examples()
        .iter()
        .map(|p| std::fs::read_to_string(p).unwrap())
        .collect();
    for e in std::fs::read_dir(examples_dir()).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|e| e == "toml") {
            continue;
        }
        let name = p.file_name().unwrap().to_str().unwrap();
        assert!(
            scenes.contains(&format!("\"{name}\"")),
            "{name} is not named by any example scene"
        );
    }
}
