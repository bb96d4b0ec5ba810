//! `stokes optimize` on a short real search: the cap height of the tiny
//! bulk-phosphor scene that minimises d. Checks that the search converges
//! to its tolerance (or stops at the noise floor), that the bracket it ends
//! with holds the best point of an independent coarse grid of runs with the
//! same seed, and the JSON it prints.

mod common;

use common::{stokes, TINY};




#[test]
fn golden_section_over_a_scene_key_with_common_random_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("tiny.toml");
    std::fs::write(&scene, TINY).unwrap();
    let out = dir.path().join("opt");
    let o = stokes([
        "optimize",
        scene.to_str().unwrap(),
        "--param",
        "cap.height_mm",
        "--range",
        "0.05..0.6",
        "--tol",
        "0.03",
        "--photons",
        "10000",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    let json_start = stdout.find("{\n").expect("JSON on stdout");
    let doc: serde_json::Value = serde_json::from_str(&stdout[json_start..]).unwrap();
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("optimize.json")).unwrap()).unwrap();
    assert_eq!(doc, saved);
    let r = &doc["result"];
    let (lo, hi) = (
        r["bracket_lo"].as_f64().unwrap(),
        r["bracket_hi"].as_f64().unwrap(),
    );
    let stop = r["stop"].as_str().unwrap();
    assert!(
        stop == "tolerance" && hi - lo <= 0.03 || stop == "noise_floor",
        "{r}"
    );
    let evals = r["evaluations"].as_array().unwrap();
    assert!(evals.len() >= 4 && evals.len() <= 20, "{}", evals.len());
    // Independent check on a coarse grid with the same seed (common random numbers).
    let mut best = (f64::INFINITY, 0.0);
    for h in [0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.6] {
        let run = dir.path().join(format!("grid-{h}"));
        let o = stokes([
            "run",
            scene.to_str().unwrap(),
            "-o",
            run.to_str().unwrap(),
            "--photons",
            "10000",
            "--set",
            &format!("cap.height_mm={h}"),
            "-q",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(run.join("metrics.json")).unwrap())
                .unwrap();
        let d = m["center"]["d"].as_f64().unwrap();
        if d < best.0 {
            best = (d, h);
        }
    }
    // The search's answer is within one grid step of the grid's best point.
    let x = r["x"].as_f64().unwrap();
    assert!(
        (x - best.1).abs() <= 0.1 + 1e-9,
        "search {x} vs grid best {:?}",
        best
    );
    // And it found a value at least as good as the grid's best, within noise.
    let bv = r["best_value"].as_f64().unwrap();
    let bse = r["best_stderr"].as_f64().unwrap();
    assert!(bv <= best.0 + 3.0 * bse.max(0.01), "{bv} vs {}", best.0);
}

#[test]
fn bad_ranges_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("tiny.toml");
    std::fs::write(&scene, TINY).unwrap();
    for range in ["0.6..0.1", "a..b", "0.1"] {
        let o = stokes([
            "optimize",
            scene.to_str().unwrap(),
            "--param",
            "cap.height_mm",
            "--range",
            range,
            "-o",
            dir.path().join("o").to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(2), "{range}");
        assert!(
            String::from_utf8_lossy(&o.stderr).contains("--range"),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
}
