//! `stokes report` end to end: synthetic metrics.json files whose d has a
//! known minimum, and a sweep of synthetic tallies through analyze.

use std::path::Path;
use std::process::Output;

mod common;

use common::stokes;

/// SplitMix64 → standard normal (Box–Muller), for reproducible noise.
struct Rng(u64);
impl Rng {
    fn u(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn z(&mut self) -> f64 {
        (-2.0 * (1.0 - self.u()).ln()).sqrt() * (std::f64::consts::TAU * self.u()).cos()
    }
}

/// d = |RGB − W|/W, W = (R + G + B)/3 (the definition in metrics.json's docs).
fn d_of(rgb: [f64; 3]) -> f64 {
    let w = rgb.iter().sum::<f64>() / 3.0;
    rgb.iter().map(|c| (c - w).powi(2)).sum::<f64>().sqrt() / w
}

/// A metrics.json with the given central R, G, B (± σ each), mode and scene.
fn write_metrics_full(
    dir: &Path,
    f: f64,
    rgb: [f64; 3],
    se: f64,
    mode: &str,
    scene: serde_json::Value,
) {
    std::fs::create_dir_all(dir).unwrap();
    let d = d_of(rgb);
    let m = serde_json::json!({
        "photons": 1000000, "mode": mode, "volume_fraction": f, "scene": "synthetic",
        "center": {"R": rgb[0], "R_stderr": se, "G": rgb[1], "G_stderr": se, "B": rgb[2], "B_stderr": se,
                   "W": (rgb[0] + rgb[1] + rgb[2]) / 3.0, "d": d, "d_stderr": 3.0 * se},
        "top": {"x": 0.3, "y": 0.31, "u_prime": 0.2, "v_prime": 0.46, "cct_k": 7000.0, "cct_k_stderr": 37.0, "duv": 0.001, "duv_stderr": 0.0004, "luminous_lm": 100.0},
        "power": {"efficiency": 0.7},
        "scene_params": scene,
    });
    std::fs::write(
        dir.join("metrics.json"),
        serde_json::to_string_pretty(&complete(m)).unwrap(),
    )
    .unwrap();
}

/// A whole metrics.json (report reads it typed, every key required): the
/// analysis of the synthetic LED tally with the leaves of `partial` put in.
fn complete(partial: serde_json::Value) -> serde_json::Value {
    fn overlay(base: &mut serde_json::Value, over: serde_json::Value) {
        match (base, over) {
            (serde_json::Value::Object(b), serde_json::Value::Object(o)) => {
                for (k, v) in o {
                    match b.get_mut(&k) {
                        Some(slot) if slot.is_object() && v.is_object() => overlay(slot, v),
                        _ => {
                            b.insert(k, v);
                        }
                    }
                }
            }
            (b, o) => *b = o,
        }
    }
    let tally = analyze::synthetic::SyntheticLed::default().tally();
    let a = analyze::metrics::analyze(&tally, None).unwrap();
    let mut doc = serde_json::to_value(&a.metrics).unwrap();
    overlay(&mut doc, partial);
    doc
}

/// R, G, B linear in f, equal at f₀: d is V-shaped with its minimum at f₀.
fn rgb_at(f: f64, f0: f64) -> [f64; 3] {
    [
        0.3 - 0.8 * (f - f0),
        0.3 - 0.1 * (f - f0),
        0.3 + 0.4 * (f - f0),
    ]
}

fn scene_with(f: f64) -> serde_json::Value {
    serde_json::json!({"name": "synthetic", "cap.height_mm": 0.25, "cap.components.0.volume_fraction": f})
}

fn report(runs: &[std::path::PathBuf], out: &Path, extra: &[&str]) -> Output {
    let mut args: Vec<std::ffi::OsString> = vec!["report".into()];
    args.extend(runs.iter().rev().map(|r| r.clone().into_os_string()));
    args.extend(["-o".into(), out.as_os_str().to_owned()]);
    args.extend(extra.iter().map(|a| a.into()));
    stokes(&args)
}

/// R, G, B smooth in f with noise of known σ, crossing at 0.118 (d V-shaped):
/// the report's optimum lies within 3 of its own standard errors of 0.118,
/// its standard error is the delta method's (not the grid spacing), and d at
/// the optimum is not negative.
#[test]
fn finds_a_known_minimum_from_metrics() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = Rng(5);
    let sigma = 0.002;
    let mut runs = Vec::new();
    for i in 0..=10 {
        let f = 0.02 * i as f64;
        let rgb = rgb_at(f, 0.118).map(|c| c + sigma * rng.z());
        let run = dir.path().join(format!("c{}", 2 * i));
        write_metrics_full(&run, f, rgb, sigma, "poly", scene_with(f));
        runs.push(run);
    }
    let out = dir.path().join("report");
    let o = report(&runs, &out, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("optimum of d"), "{stdout}");
    assert!(
        !stdout.contains("note: the minimum lies at the end"),
        "{stdout}"
    );
    let opt: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("optimum.json")).unwrap()).unwrap();
    let x = opt["fit"]["x_opt"].as_f64().unwrap();
    let se = opt["fit"]["x_opt_stderr"].as_f64().unwrap();
    assert_eq!(opt["fit"]["method"], "objective_of_channel_fits");
    assert!(se > 1e-4 && se < 0.01, "{opt}");
    assert!((x - 0.118).abs() < 3.0 * se, "x* = {x} ± {se}");
    assert!(opt["fit"]["y_opt"].as_f64().unwrap() >= 0.0, "{opt}");
    // The optimum is not just the best grid point.
    assert!((x - opt["fit"]["best_grid_x"].as_f64().unwrap()).abs() > 1e-9);
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 12);
    assert!(lines[0].starts_with("run,volume_fraction,R,R_stderr,G,G_stderr,B,B_stderr,d,d_stderr,x,y,cct_k,duv,luminous_lm,efficiency,photons"), "{}", lines[0]);
    assert!(
        lines[1].starts_with("c0,0,"),
        "sorted by concentration: {}",
        lines[1]
    );
    for p in ["rgbd", "spectra", "angular", "chromaticity"] {
        let svg = std::fs::read_to_string(out.join(format!("{p}.svg"))).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"),
            "{p}.svg"
        );
        let png = std::fs::read(out.join(format!("{p}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{p}.png");
    }
}

/// The table: a run column, the parameter as the fraction the optimum is
/// quoted in, each value rounded to its error (σ = 0.0020 → R to 4
/// decimals, d ± 0.006, CCT ± 37 K → to tens), and the units named.
#[test]
fn the_table_names_runs_and_units_and_rounds_to_the_errors() {
    let dir = tempfile::tempdir().unwrap();
    let runs: Vec<_> = (0..5)
        .map(|i| {
            let f = 0.04 * i as f64;
            let run = dir.path().join(format!("run{i}"));
            write_metrics_full(&run, f, rgb_at(f, 0.09), 0.002, "poly", scene_with(f));
            run
        })
        .collect();
    let o = report(&runs, &dir.path().join("rep"), &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    let lines: Vec<&str> = stdout.lines().collect();
    assert!(
        lines[0].starts_with("run ") && lines[0].contains("volume fraction"),
        "{stdout}"
    );
    let row: Vec<&str> = lines[3].split_whitespace().collect();
    assert_eq!(row[0], "run2", "{stdout}");
    assert_eq!(row[1], "0.08", "the parameter as a fraction: {stdout}");
    let rgb = rgb_at(0.08, 0.09);
    assert_eq!(
        row[2],
        format!("{:.4}", rgb[0]),
        "R rounded to its error 0.0020: {stdout}"
    );
    assert_eq!(row[5], format!("{:.3}", d_of(rgb)), "{stdout}");
    assert_eq!(&row[6..8], ["±", "0.006"], "{stdout}");
    assert_eq!(row[8], "7000", "CCT to tens (± 37 K): {stdout}");
    assert!(
        stdout.contains("W/mm² per W"),
        "R, G, B carry their unit: {stdout}"
    );
    let opt = lines
        .iter()
        .find(|l| l.starts_with("optimum of d"))
        .expect("optimum line");
    // x* ± its error: the error with at most two significant digits.
    let pm = opt.split(" = ").nth(1).unwrap();
    let err = pm
        .split(" ± ")
        .nth(1)
        .unwrap()
        .split_whitespace()
        .next()
        .unwrap();
    let digits = err.trim_start_matches(['0', '.']).len();
    assert!((1..=2).contains(&digits), "{opt}");
}

/// A sweep whose d falls all the way to its last run: the minimum of the
/// fits is at the end of the data, and the report says so.
#[test]
fn an_optimum_at_the_end_of_the_runs_is_flagged() {
    let dir = tempfile::tempdir().unwrap();
    let runs: Vec<_> = (0..5)
        .map(|i| {
            let f = 0.02 * i as f64;
            let run = dir.path().join(format!("c{i}"));
            write_metrics_full(&run, f, rgb_at(f, 0.3), 0.002, "poly", scene_with(f));
            run
        })
        .collect();
    let out = dir.path().join("rep");
    let o = report(&runs, &out, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("note: the minimum lies at the end of the runs"),
        "{stdout}"
    );
    let opt: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("optimum.json")).unwrap()).unwrap();
    assert_eq!(opt["fit"]["inside"], false);
    assert!(
        opt["fit"]["x_opt"].as_f64().unwrap() <= 0.08 + 1e-12,
        "never beyond the data: {opt}"
    );
}

/// Runs of different modes, or of scenes that differ in more than the
/// swept parameter, are refused with the difference named; naming the
/// varying scene key with --param reports the sweep over it.
#[test]
fn unrelated_runs_are_refused_unless_the_varying_parameter_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let mut runs = Vec::new();
    for i in 0..4 {
        let f = 0.04 * i as f64;
        let run = dir.path().join(format!("m{i}"));
        write_metrics_full(
            &run,
            f,
            rgb_at(f, 0.06),
            0.002,
            if i == 3 { "mono" } else { "poly" },
            scene_with(f),
        );
        runs.push(run);
    }
    let o = report(&runs, &dir.path().join("r1"), &[]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("transport modes") && err.contains("mono: m3"),
        "{err}"
    );
    assert!(!dir.path().join("r1").join("optimum.json").exists());

    // A geometry sweep: only cap.height_mm differs.
    let mut geo = Vec::new();
    for i in 0..4 {
        let h = 0.2 + 0.05 * i as f64;
        let run = dir.path().join(format!("h{i}"));
        let scene = serde_json::json!({"name": "synthetic", "cap.height_mm": h, "cap.components.0.volume_fraction": 0.1});
        write_metrics_full(&run, 0.1, rgb_at(h, 0.27), 0.002, "poly", scene);
        geo.push(run);
    }
    let o = report(&geo, &dir.path().join("r2"), &[]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("cap.height_mm") && err.contains("--param cap.height_mm"),
        "{err}"
    );
    let o = report(&geo, &dir.path().join("r3"), &["--param", "cap.height_mm"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(dir.path().join("r3").join("sweep.csv")).unwrap();
    assert!(csv.starts_with("run,cap.height_mm,"), "{csv}");
    let opt: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("r3").join("optimum.json")).unwrap(),
    )
    .unwrap();
    assert!(
        (opt["fit"]["x_opt"].as_f64().unwrap() - 0.27).abs() < 0.01,
        "{opt}"
    );

    // A different scene among the concentration runs.
    let other = dir.path().join("dome");
    let scene = serde_json::json!({"name": "dome", "cap.height_mm": 0.9, "cap.components.0.volume_fraction": 0.1});
    write_metrics_full(&other, 0.1, rgb_at(0.1, 0.06), 0.002, "poly", scene);
    let mut mixed = runs[..3].to_vec();
    mixed.push(other);
    let o = report(&mixed, &dir.path().join("r4"), &[]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("different scenes") && err.contains("dome"),
        "{err}"
    );
}

/// `stokes run` records the resolved scene in metrics.json, so a sweep of
/// the cap height made with --set reports over `--param cap.height_mm`.
#[test]
fn real_runs_record_their_scene_and_a_geometry_sweep_reports() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("tiny.toml");
    std::fs::write(&scene, common::TINY).unwrap();
    let mut runs = Vec::new();
    for h in [0.1, 0.25, 0.4] {
        let run = dir.path().join(format!("h{h}"));
        let o = stokes([
            "run",
            scene.to_str().unwrap(),
            "-o",
            run.to_str().unwrap(),
            "--photons",
            "2000",
            "--set",
            &format!("cap.height_mm={h}"),
            "-q",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(run.join("metrics.json")).unwrap())
                .unwrap();
        assert_eq!(
            m["scene_params"]["cap.height_mm"].as_f64(),
            Some(h),
            "{}",
            m["scene_params"]
        );
        assert_eq!(m["scene_params"]["name"], "tiny");
        assert!(m["scene_params"].get("run.photons").is_none());
        runs.push(run);
    }
    // A stale scene file (another scene's hash) is not taken for this tally's.
    let side = runs[0].join("scene.tally.scene.json");
    let mut doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&side).unwrap()).unwrap();
    doc["scene_hash"] = serde_json::json!("00".repeat(32));
    std::fs::write(&side, doc.to_string()).unwrap();
    let again = dir.path().join("again");
    let o = stokes([
        "analyze",
        "-q",
        runs[0].join("scene.tally").to_str().unwrap(),
        "-o",
        again.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(again.join("metrics.json")).unwrap())
            .unwrap();
    assert!(m["scene_params"].is_null(), "{}", m["scene_params"]);
    let o = report(&runs, &dir.path().join("r"), &[]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "volume_fraction is not what varies"
    );
    let o = report(&runs, &dir.path().join("r"), &["--param", "cap.height_mm"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("run "));
}

#[test]
fn sweep_of_synthetic_tallies_gives_montage_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let mut runs = Vec::new();
    for (i, blue) in [0.9, 0.5, 0.3, 0.2, 0.1].iter().enumerate() {
        let t = dir.path().join(format!("t{i}.tally"));
        let vf = format!("{}", 0.04 * i as f64);
        let b = format!("{blue}");
        let o = stokes([
            "analyze",
            "--write-synthetic-tally",
            t.to_str().unwrap(),
            "--synthetic-pixels",
            "16",
            "--synthetic-photons",
            "20000",
            "--synthetic-blue-fraction",
            &b,
            "--synthetic-volume-fraction",
            &vf,
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let run = dir.path().join(format!("r{i}"));
        let o = stokes([
            "analyze",
            "-q",
            t.to_str().unwrap(),
            "-o",
            run.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        runs.push(run);
    }
    let out = dir.path().join("rep");
    let mut args = vec!["report".to_string()];
    args.extend(runs.iter().map(|r| r.display().to_string()));
    args.extend(["-o".into(), out.display().to_string()]);
    let o = stokes(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let png = std::fs::read(out.join("montage.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    // Width: 5 tiles of 128 px + 10 px gaps (PNG IHDR width at bytes 16..20).
    let w = u32::from_be_bytes(png[16..20].try_into().unwrap());
    assert_eq!(w, 5 * (128 + 10) + 10);
    let spectra = std::fs::read_to_string(out.join("spectra.svg")).unwrap();
    assert_eq!(spectra.matches("<polyline").count(), 5);
}

#[test]
fn missing_or_foreign_inputs_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let o = stokes([
        "report",
        dir.path().join("nope").to_str().unwrap(),
        "-o",
        dir.path().join("r").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("metrics.json"));
    std::fs::write(dir.path().join("metrics.json"), "{\"hello\": 1}").unwrap();
    let o = stokes([
        "report",
        dir.path().to_str().unwrap(),
        "-o",
        dir.path().join("r").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr)
            .contains("not a metrics.json written by `stokes analyze`"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// A design study over (volume fraction, cap.height_mm): R, G, B smooth in
/// both, all equal at (0.103, 0.262), so d is 0 there. On a 3×3 grid with
/// noise of known σ the report lists every point with both values, names the
/// smallest-d run as the best, and the response-surface optimum lies within
/// 3 of its standard errors of the truth in each parameter; on a 2×3 grid it
/// gives the best run and says why there is no surface.
#[test]
fn a_design_study_over_two_parameters_reports_the_grid_and_its_optimum() {
    let truth = [0.103, 0.262];
    let rgb = |f: f64, h: f64| {
        let (a, b) = ((f - truth[0]) / 0.02, (h - truth[1]) / 0.05);
        [
            0.3 - 0.09 * a + 0.03 * b,
            0.3 + 0.015 * a - 0.06 * b,
            0.3 + 0.06 * a + 0.045 * b + 0.003 * b * b,
        ]
    };
    let dir = tempfile::tempdir().unwrap();
    let mut rng = Rng(17);
    let sigma = 0.0005;
    for (nf, name) in [(3usize, "full"), (2, "two")] {
        let mut runs = Vec::new();
        let mut best = (f64::INFINITY, String::new());
        for i in 0..nf {
            for j in 0..3 {
                let (f, h) = (0.08 + 0.02 * i as f64, 0.2 + 0.05 * j as f64);
                let v = rgb(f, h).map(|c| c + sigma * rng.z());
                let run = dir
                    .path()
                    .join(name)
                    .join(format!("concentration-{f}_cap.height_mm-{h}"));
                let scene = serde_json::json!({"name": "synthetic", "cap.height_mm": h, "cap.components.0.volume_fraction": f});
                write_metrics_full(&run, f, v, sigma, "poly", scene);
                if d_of(v) < best.0 {
                    best = (
                        d_of(v),
                        run.file_name().unwrap().to_string_lossy().into_owned(),
                    );
                }
                runs.push(run);
            }
        }
        let out = dir.path().join(name).join("report");
        // One parameter is refused (the height varies too), with the fix named.
        let o = report(&runs, &out, &[]);
        assert_eq!(o.status.code(), Some(2));
        assert!(
            String::from_utf8_lossy(&o.stderr).contains("--param cap.height_mm"),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        let o = report(&runs, &out, &["--param", "volume_fraction,cap.height_mm"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let table = String::from_utf8_lossy(&o.stdout);
        let header = table.lines().next().unwrap();
        assert!(
            header.contains("volume fraction") && header.contains("height_mm"),
            "{table}"
        );
        for r in &runs {
            let n = r.file_name().unwrap().to_string_lossy();
            assert!(
                table.lines().any(|l| l.starts_with(&*n)),
                "{n} missing:\n{table}"
            );
        }
        assert!(table.contains(&format!("best run: {}", best.1)), "{table}");
        let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
        assert!(
            csv.starts_with("run,volume_fraction,cap.height_mm,R,"),
            "{csv}"
        );
        assert_eq!(csv.lines().count(), 1 + runs.len());
        let opt: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("optimum.json")).unwrap())
                .unwrap();
        assert_eq!(
            opt["params"],
            serde_json::json!(["volume_fraction", "cap.height_mm"])
        );
        assert_eq!(opt["best"]["run"], best.1.as_str());
        assert!(
            opt.get("fit").is_none() && opt.get("param").is_none(),
            "{opt}"
        );
        assert_eq!(opt["runs"].as_array().unwrap().len(), runs.len());
        if nf == 3 {
            let s = &opt["surface"];
            assert_eq!(s["method"], "objective_of_channel_surfaces");
            for i in 0..2 {
                let (x, se) = (
                    s["x_opt"][i].as_f64().unwrap(),
                    s["x_opt_stderr"][i].as_f64().unwrap(),
                );
                assert!(
                    se > 0.0 && (x - truth[i]).abs() < 3.0 * se,
                    "parameter {i}: {x} ± {se} vs {}",
                    truth[i]
                );
            }
            assert!(s["inside"].as_bool().unwrap(), "{s}");
            assert!(
                table.contains("optimum of d: volume_fraction = "),
                "{table}"
            );
        } else {
            assert!(opt["surface"].is_null(), "{opt}");
            assert!(
                opt["surface_error"]
                    .as_str()
                    .unwrap()
                    .contains("at least 3 values"),
                "{opt}"
            );
            assert!(table.contains("no response-surface optimum"), "{table}");
        }
    }
}
