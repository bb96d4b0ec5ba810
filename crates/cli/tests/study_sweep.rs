//! `make sweep PARAMS=…` end to end (pipelines/sweep.mk): a 3 × 3 design
//! study over the concentration and a mesh key (cap.height_mm) of the
//! reference scene with few photons. Every grid point is its own run
//! directory, traced with its own .spectra and .ply (trace refuses a mesh of
//! another height, so the study only runs if they match), recorded with its
//! values; the report's table lists every point with both values, names the
//! smallest-d run as the best (checked against the runs' own metrics.json),
//! and a second `make sweep` traces nothing.

use std::path::Path;
use std::process::Command;

const PARAMS: &str = "concentration=0.08,0.1,0.12 cap.height_mm=0.2,0.25,0.3";

fn make_sweep(out: &Path) -> (String, String) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let o = Command::new("make")
        .current_dir(&root)
        .env_remove("MAKEFLAGS")
        .env_remove("MAKELEVEL")
        .args(["--no-print-directory", "sweep"])
        .arg(format!("PARAMS={PARAMS}"))
        .arg(format!("OUT={}", out.display()))
        .args(["PHOTONS=20000", "THREADS=1", "CARGO=true"])
        .arg(format!("STOKES={}", env!("CARGO_BIN_EXE_stokes")))
        .output()
        .expect("make runs");
    let (stdout, stderr) = (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    );
    assert!(o.status.success(), "make sweep failed:\n{stdout}\n{stderr}");
    (stdout, stderr)
}

#[test]
fn make_sweep_runs_a_design_study_over_two_parameters() {
    if Command::new("make").arg("--version").output().is_err() {
        eprintln!("SKIPPED: make not found");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("study");
    let (stdout, _) = make_sweep(&out);
    let mut best = (f64::INFINITY, String::new());
    let mut names = Vec::new();
    for f in ["0.08", "0.1", "0.12"] {
        for h in ["0.2", "0.25", "0.3"] {
            let name = format!("concentration-{f}_cap.height_mm-{h}");
            let run = out.join(&name);
            for file in [
                "scene.spectra",
                "scene.ply",
                "scene.tally",
                "trace.stamp",
                "metrics.json",
            ] {
                assert!(run.join(file).is_file(), "{name}/{file} missing");
            }
            let m: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(run.join("metrics.json")).unwrap())
                    .unwrap();
            let p = &m["scene_params"];
            assert_eq!(
                p["cap.height_mm"].as_f64(),
                Some(h.parse().unwrap()),
                "{name}: {p}"
            );
            assert_eq!(
                m["volume_fraction"].as_f64(),
                Some(f.parse().unwrap()),
                "{name}"
            );
            let d = m["center"]["d"].as_f64().unwrap();
            if d < best.0 {
                best = (d, name.clone());
            }
            names.push(name);
        }
    }
    let table = std::fs::read_to_string(out.join("report/table.txt")).unwrap();
    assert!(
        stdout.contains(table.lines().next().unwrap()),
        "make sweep prints the table"
    );
    let header = table.lines().next().unwrap();
    assert!(
        header.contains("volume fraction") && header.contains("height_mm"),
        "{table}"
    );
    for n in &names {
        assert_eq!(
            table
                .lines()
                .filter(|l| l.starts_with(&format!("{n} ")))
                .count(),
            1,
            "{n}:\n{table}"
        );
    }
    assert!(
        table.contains(&format!("best run: {} ", best.1)),
        "best {}:\n{table}",
        best.1
    );
    let opt: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report/optimum.json")).unwrap())
            .unwrap();
    assert_eq!(
        opt["params"],
        serde_json::json!(["volume_fraction", "cap.height_mm"])
    );
    assert_eq!(opt["best"]["run"], best.1.as_str());
    assert_eq!(opt["runs"].as_array().unwrap().len(), 9);
    // The surface is fitted over the 3 × 3 grid, or its absence is explained.
    match opt["surface"].as_object() {
        Some(s) => {
            assert_eq!(s["fit_x"].as_array().unwrap().len(), 9);
            for i in 0..2 {
                let x = s["x_opt"][i].as_f64().unwrap();
                let (lo, hi) = (
                    s["fit_lower"][i].as_f64().unwrap(),
                    s["fit_upper"][i].as_f64().unwrap(),
                );
                assert!(lo <= x && x <= hi, "{s:?}");
            }
        }
        None => assert!(opt["surface_error"].is_string(), "{opt}"),
    }
    let csv = std::fs::read_to_string(out.join("report/sweep.csv")).unwrap();
    assert!(
        csv.starts_with("run,volume_fraction,cap.height_mm,"),
        "{csv}"
    );

    // Up to date: nothing is traced again.
    let (again, _) = make_sweep(&out);
    assert!(
        !again.contains("stokes trace") && !again.contains(" trace "),
        "{again}"
    );
}
