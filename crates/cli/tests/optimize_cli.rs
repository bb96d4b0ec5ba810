//! `stokes optimize` on a short real search: the cap height of the tiny
//! bulk-phosphor scene that minimises d. Checks that the search converges
//! to its tolerance (or stops at the noise floor), that the bracket it ends
//! with holds the best point of an independent coarse grid of runs with the
//! same seed, and the JSON it prints; that it gives one answer, warns of
//! the range's edge only there, and keeps only the best evaluation's tally.

mod common;

use std::path::Path;

use common::{stokes, TINY};

fn optimize(scene: &Path, out: &Path, range: &str, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "optimize",
        scene.to_str().unwrap(),
        "--param",
        "cap.height_mm",
        "--range",
        range,
        "--photons",
        "5000",
        "-o",
        out.to_str().unwrap(),
    ];
    args.extend(extra);
    stokes(args)
}

/// Without --json: a table and one answer on stdout (no JSON), no edge
/// note for a minimum inside the range, the seed recorded, and only the
/// best evaluation keeps its tally.
#[test]
fn one_answer_no_false_edge_note_and_only_the_best_tally_kept() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("tiny.toml");
    std::fs::write(&scene, TINY).unwrap();
    let out = dir.path().join("opt");
    let o = optimize(&scene, &out, "0.12..0.36", &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        !stdout.contains('{'),
        "no JSON on stdout without --json: {stdout}"
    );
    let answers: Vec<&str> = stdout
        .lines()
        .filter(|l| l.starts_with("cap.height_mm = "))
        .collect();
    assert_eq!(answers.len(), 1, "{stdout}");
    assert!(answers[0].contains(" ± "), "{stdout}");
    assert!(
        !stdout.contains("parabola") && !stdout.contains("best evaluated"),
        "{stdout}"
    );
    assert!(
        !stdout.contains("may lie outside"),
        "the minimum (≈ 0.22) is inside: {stdout}"
    );
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("optimize.json")).unwrap()).unwrap();
    assert_eq!(doc["seed"], 3, "the scene's run.seed is recorded");
    assert_eq!(doc["answer"]["at_range_edge"], false);
    let x = doc["answer"]["x"].as_f64().unwrap();
    assert!((0.12..=0.36).contains(&x), "{doc}");
    // The printed answer is the recorded one, rounded to its error.
    let printed: f64 = answers[0]["cap.height_mm = ".len()..]
        .split(" ± ")
        .next()
        .unwrap()
        .parse()
        .unwrap();
    let se = doc["answer"]["x_stderr"].as_f64().unwrap();
    assert!((printed - x).abs() <= se, "{printed} vs {x} ± {se}");
    let evals = doc["result"]["evaluations"].as_array().unwrap().len();
    assert!(
        evals >= 5,
        "the noise floor waits for 5 evaluations: {evals}"
    );
    let best = doc["best_run"].as_str().unwrap();
    let mut tallies = 0;
    for i in 1..=evals {
        let run = out.join(format!("eval-{i:02}"));
        assert!(run.join("metrics.json").exists(), "{}", run.display());
        if run.join("scene.tally").exists() {
            tallies += 1;
            assert_eq!(run.to_str().unwrap(), best);
        }
    }
    assert_eq!(tallies, 1);
    // --keep-all keeps them.
    let all = dir.path().join("all");
    let o = optimize(
        &scene,
        &all,
        "0.12..0.36",
        &["--keep-all", "--max-evals", "5"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!((1..=5).all(|i| all
        .join(format!("eval-{i:02}"))
        .join("scene.tally")
        .exists()));
}

/// A range that ends above the minimum: the search walks to its low end, and
/// the note says so.
#[test]
fn the_edge_note_appears_at_an_edge() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("tiny.toml");
    std::fs::write(&scene, TINY).unwrap();
    let out = dir.path().join("opt");
    let o = optimize(&scene, &out, "0.4..0.6", &["--max-evals", "8"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("may lie outside --range"), "{stdout}");
    assert!(
        !stdout.lines().any(|l| l.starts_with("cap.height_mm = ")),
        "no number for an optimum outside: {stdout}"
    );
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("optimize.json")).unwrap()).unwrap();
    assert_eq!(doc["answer"]["at_range_edge"], true, "{doc}");
}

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
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // --json: stdout is the JSON and nothing else.
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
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
    // The answer is within one grid step of the grid's best point.
    let x = doc["answer"]["x"].as_f64().unwrap();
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
