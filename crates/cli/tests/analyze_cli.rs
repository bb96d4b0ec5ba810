//! `stokes analyze` end to end in temp dirs, on synthetic tallies (the toy
//! LED of `analyze::synthetic`, written by the hidden
//! `--write-synthetic-tally`), so these run without transport.

mod common;

use std::path::Path;
use std::process::{Command, Output};

fn stokes(args: &[&dyn AsRef<std::ffi::OsStr>]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stokes"))
        .args(args.iter().map(|a| a.as_ref()))
        .output()
        .expect("run stokes")
}

fn synthetic(path: &Path, extra: &[&str]) {
    let mut args: Vec<&dyn AsRef<std::ffi::OsStr>> =
        vec![&"analyze", &"--write-synthetic-tally", &path];
    for e in extra {
        args.push(e);
    }
    let o = stokes(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn writes_every_output_with_every_spec_key() {
    let dir = tempfile::tempdir().unwrap();
    let tally = dir.path().join("s.tally");
    synthetic(
        &tally,
        &["--synthetic-pixels", "16", "--synthetic-photons", "50000"],
    );
    let info = tally::RunInfo {
        elapsed_s: 12.5,
        elapsed_s_last_run: 2.5,
        photons_last_run: 10_000,
        photons_per_s: 4000.0,
        photons_total: 50_000,
        threads: 2,
        host: "test".into(),
        producer: "stokes test".into(),
    };
    tally::write_run_sidecar(&tally, &info).unwrap();
    let out = dir.path().join("out");
    let o = stokes(&[&"analyze", &tally, &"-o", &out]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("center") && stdout.contains(" d "),
        "{stdout}"
    );
    for f in [
        "metrics.json",
        "spectra.csv",
        "angular.csv",
        "image.exr",
        "image.png",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    // No temp files left behind.
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.contains(".tmp")), "{names:?}");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    for k in ["photons", "mode", "elapsed_s"] {
        assert!(m.get(k).is_some(), "{k}");
    }
    assert_eq!(m["elapsed_s"], 12.5);
    // A sidecar that is not a run record: a warning naming it, no elapsed_s.
    std::fs::write(
        dir.path().join("s.tally.run.json"),
        r#"{"elapsed_s": 12.5, "threads": 2}"#,
    )
    .unwrap();
    let again = dir.path().join("again");
    let o = stokes(&[&"analyze", &tally, &"-o", &again]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("warning") && err.contains("s.tally.run.json"),
        "{err}"
    );
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(again.join("metrics.json")).unwrap())
            .unwrap();
    assert!(m["elapsed_s"].is_null(), "{}", m["elapsed_s"]);
    for b in common::BUCKETS {
        assert!(
            m["buckets"][b].is_number() && m["buckets"][format!("{b}_stderr")].is_number(),
            "buckets.{b}"
        );
    }
    for k in ["R", "G", "B", "W", "d", "d_stderr"] {
        assert!(m["center"][k].is_number(), "center.{k}");
    }
    for k in [
        "X",
        "Y",
        "Z",
        "x",
        "y",
        "u_prime",
        "v_prime",
        "cct_k",
        "duv",
        "radiant_w",
        "luminous_lm",
    ] {
        assert!(
            m["top"][k].is_number() && m["top"][format!("{k}_stderr")].is_number(),
            "top.{k}"
        );
    }
    for k in ["in_w", "out_w", "stokes_loss_w"] {
        assert!(m["power"][k].is_number(), "power.{k}");
    }
    for k in ["scatter", "fluoresce", "interface", "total"] {
        assert!(m["events"][k].is_u64(), "events.{k}");
    }
    assert!(m["spot"]["squareness"].is_number());
    let angular = std::fs::read_to_string(out.join("angular.csv")).unwrap();
    assert!(angular.starts_with(
        "theta_min_deg,theta_max_deg,power_w,x,y,u_prime,v_prime,cct_k,duv,delta_uv_prime\n"
    ));
    assert_eq!(angular.lines().count(), 1 + 18);
}

#[test]
fn foreign_damaged_and_other_version_tallies_exit_2_with_a_clear_message() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good.tally");
    synthetic(
        &good,
        &["--synthetic-pixels", "4", "--synthetic-photons", "4000"],
    );
    let bytes = std::fs::read(&good).unwrap();
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "foreign.tally",
            b"solid cube\nfacet normal 0 0 1\n".repeat(8),
            "not a stokes tally",
        ),
        ("cut.tally", bytes[..bytes.len() / 3].to_vec(), "truncated"),
        (
            "flipped.tally",
            {
                let mut b = bytes.clone();
                let i = b.len() - 100;
                b[i] ^= 0x55;
                b
            },
            "damaged",
        ),
        (
            "v7.tally",
            {
                let mut b = bytes.clone();
                b[8..12].copy_from_slice(&7u32.to_le_bytes());
                b
            },
            "version 7",
        ),
    ];
    for (name, content, needle) in cases {
        let p = dir.path().join(name);
        std::fs::write(&p, content).unwrap();
        let out = dir.path().join(format!("out-{name}"));
        let o = stokes(&[&"analyze", &p, &"-o", &out]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains(needle) && err.contains(name), "{name}: {err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(!out.join("metrics.json").exists());
    }
    let o = stokes(&[&"analyze", &dir.path().join("missing.tally")]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing.tally"));
}
