//! `stokes report` end to end: synthetic metrics.json files whose d has a
//! known minimum, and a sweep of synthetic tallies through analyze.

use std::path::Path;
use std::process::{Command, Output};

fn stokes<I: IntoIterator<Item = S>, S: AsRef<std::ffi::OsStr>>(args: I) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stokes"))
        .args(args)
        .output()
        .expect("run stokes")
}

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

fn write_metrics(dir: &Path, f: f64, d: f64, se: f64) {
    std::fs::create_dir_all(dir).unwrap();
    let m = serde_json::json!({
        "photons": 1000000, "mode": "poly", "volume_fraction": f,
        "center": {"R": 0.3, "R_stderr": 0.001, "G": 0.32, "G_stderr": 0.001, "B": 0.3 + d, "B_stderr": 0.001, "W": 0.33, "d": d, "d_stderr": se},
        "top": {"x": 0.3, "y": 0.31, "u_prime": 0.2, "v_prime": 0.46, "cct_k": 7000.0, "duv": 0.001, "luminous_lm": 100.0},
        "power": {"efficiency": 0.7},
    });
    std::fs::write(
        dir.join("metrics.json"),
        serde_json::to_string_pretty(&m).unwrap(),
    )
    .unwrap();
}

/// d(f) = 0.05 + 40 (f − 0.118)² + N(0, σ²) on the sweep's grid: the report's
/// optimum lies within 3 of its own standard errors of 0.118, and its
/// standard error is the one of the delta method (not the grid spacing).
#[test]
fn finds_a_known_minimum_from_metrics() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = Rng(5);
    let sigma = 0.003;
    let mut runs = Vec::new();
    for i in 0..=10 {
        let f = 0.02 * i as f64;
        let d = 0.05 + 40.0 * (f - 0.118).powi(2) + sigma * rng.z();
        let run = dir.path().join(format!("c{}", 2 * i));
        write_metrics(&run, f, d, sigma);
        runs.push(run);
    }
    let out = dir.path().join("report");
    let mut args: Vec<std::ffi::OsString> = vec!["report".into()];
    args.extend(runs.iter().rev().map(|r| r.clone().into_os_string()));
    args.extend(["-o".into(), out.clone().into_os_string()]);
    let o = stokes(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("optimum of d"));
    let opt: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("optimum.json")).unwrap()).unwrap();
    let x = opt["fit"]["x_opt"].as_f64().unwrap();
    let se = opt["fit"]["x_opt_stderr"].as_f64().unwrap();
    assert!(se > 1e-4 && se < 0.01, "{opt}");
    assert!((x - 0.118).abs() < 3.0 * se, "x* = {x} ± {se}");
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
    // Width: 5 tiles of 128 px + gaps (PNG IHDR width at bytes 16..20).
    let w = u32::from_be_bytes(png[16..20].try_into().unwrap());
    assert_eq!(w, 5 * (128 + 8) + 8);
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
        String::from_utf8_lossy(&o.stderr).contains("center.d"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}
