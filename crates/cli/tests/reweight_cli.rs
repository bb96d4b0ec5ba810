//! End-to-end tests of reweighting (`stokes trace --reweight`, docs/physics.md §2.7):
//! the curve of one reweighted run agrees with direct traces at the other
//! concentrations within 3σ (σ from the batch-means errors of both), the
//! shards of a reweighted run merge into the unsharded tally byte for byte,
//! and what reweighting cannot do is refused by name.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn reference_scene() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/scenes/white-led.toml")
}

fn stokes(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stokes"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run stokes")
}

fn ok(o: Output) -> Output {
    assert!(
        o.status.success(),
        "exit {:?}: {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// A directory with the reference scene's optical data as `ref.spectra`.
fn reference_dir() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let scene = reference_scene();
    ok(stokes(
        &["spectra", scene.to_str().unwrap(), "-o", "ref.spectra"],
        dir.path(),
    ));
    dir
}

/// `stokes trace` of the reference scene (analytic cap, mono) into `out`.
fn trace(dir: &Path, out: &str, extra: &[&str]) -> Output {
    let scene = reference_scene();
    let mut args = vec![
        "trace",
        scene.to_str().unwrap(),
        "--geometry",
        "analytic",
        "--spectra",
        "ref.spectra",
        "--mode",
        "mono",
        "-q",
        "-o",
        out,
    ];
    args.extend_from_slice(extra);
    stokes(&args, dir)
}

/// The rows of a CSV as maps from column name to value.
fn csv_rows(text: &str) -> Vec<std::collections::HashMap<String, f64>> {
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    lines
        .map(|l| {
            head.iter()
                .zip(l.split(','))
                .map(|(k, v)| (k.to_string(), v.parse::<f64>().unwrap_or(f64::NAN)))
                .collect()
        })
        .collect()
}

fn metrics(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap()
}

/// One run at 12 % reweighted over 9 … 15 % against direct runs at 9 % and
/// 15 % (the ends of the range, where the weights spread most): R, G, B, d
/// of the central zone and every bucket agree within 3σ of the difference,
/// σ² the sum of both batch-means variances; and the ESS is N at s = 1 and
/// falls away from it.
#[test]
fn one_reweighted_run_agrees_with_direct_traces_at_other_concentrations() {
    let dir = reference_dir();
    let d = dir.path();
    ok(trace(
        d,
        "rw.tally",
        &[
            "--concentration",
            "0.12",
            "--photons",
            "200000",
            "--seed",
            "11",
            "--reweight",
            "0.75..1.25:21",
        ],
    ));
    std::fs::create_dir_all(d.join("rw")).unwrap();
    ok(stokes(&["analyze", "rw.tally", "-o", "rw", "-q"], d));
    let curve = csv_rows(&std::fs::read_to_string(d.join("rw/curve.csv")).unwrap());
    assert_eq!(curve.len(), 21);
    let at_one = &curve[10];
    assert!((at_one["volume_fraction"] - 0.12).abs() < 1e-12);
    assert!(
        (at_one["ess"] - 200000.0).abs() < 1e-3 * 200000.0,
        "{}",
        at_one["ess"]
    );
    assert!(curve[0]["ess"] < 0.5 * at_one["ess"] && curve[20]["ess"] < 0.5 * at_one["ess"]);
    // At s = 1 the curve is the plain tally's own numbers.
    std::fs::create_dir_all(d.join("rw_plain")).unwrap();
    let m = {
        ok(stokes(&["analyze", "rw.tally", "-o", "rw_plain", "-q"], d));
        metrics(&d.join("rw_plain"))
    };
    for k in ["R", "G", "B", "d"] {
        let a = at_one[k];
        let b = m["center"][k].as_f64().unwrap();
        assert!((a - b).abs() <= 1e-9 * b.abs(), "{k}: {a} vs {b}");
    }

    for (row, c, seed) in [(0, "0.09", "21"), (20, "0.15", "31")] {
        let out = format!("direct{c}.tally");
        ok(trace(
            d,
            &out,
            &["--concentration", c, "--photons", "200000", "--seed", seed],
        ));
        let mdir = d.join(format!("direct{c}"));
        std::fs::create_dir_all(&mdir).unwrap();
        ok(stokes(
            &["analyze", &out, "-o", mdir.to_str().unwrap(), "-q"],
            d,
        ));
        let m = metrics(&mdir);
        let p = &curve[row];
        assert!((p["volume_fraction"] - c.parse::<f64>().unwrap()).abs() < 1e-12);
        let mut checks: Vec<(String, f64, f64, f64, f64)> = ["R", "G", "B", "d"]
            .iter()
            .map(|k| {
                (
                    k.to_string(),
                    p[*k],
                    p[&format!("{k}_stderr")],
                    m["center"][*k].as_f64().unwrap(),
                    m["center"][&format!("{k}_stderr")].as_f64().unwrap(),
                )
            })
            .collect();
        for b in ["exit.top", "exit.side", "exit.bottom", "absorbed.die"] {
            checks.push((
                b.to_string(),
                p[&format!("bucket.{b}")],
                p[&format!("bucket.{b}_stderr")],
                m["buckets"][b].as_f64().unwrap(),
                m["buckets"][&format!("{b}_stderr")].as_f64().unwrap(),
            ));
        }
        for (k, a, sa, b, sb) in checks {
            let sigma = (sa * sa + sb * sb).sqrt();
            assert!(sigma > 0.0 && sigma.is_finite(), "{c} {k}: σ {sigma}");
            assert!(
                (a - b).abs() <= 3.0 * sigma,
                "at {c}: {k} reweighted {a} ± {sa}, direct {b} ± {sb} ({:.1}σ)",
                (a - b).abs() / sigma
            );
        }
    }
}

/// Shards of a reweighted run merge into the unsharded tally byte for
/// byte (the section's totals are fixed point, its records in batch
/// order); continuing a tally with other factors is refused.
#[test]
fn reweighted_shards_merge_byte_identically_and_factors_must_match() {
    let dir = reference_dir();
    let d = dir.path();
    let common = [
        "--photons",
        "6000",
        "--batch-photons",
        "500",
        "--reweight",
        "0.8..1.2:5",
    ];
    ok(trace(d, "all.tally", &common));
    for s in ["0/3", "1/3", "2/3"] {
        let out = format!("s{}.tally", &s[..1]);
        let mut a = common.to_vec();
        a.extend_from_slice(&["--shard", s, "--threads", "1"]);
        ok(trace(d, &out, &a));
    }
    ok(stokes(
        &["merge", "s0.tally", "s1.tally", "s2.tally", "-o", "m.tally"],
        d,
    ));
    let all = std::fs::read(d.join("all.tally")).unwrap();
    let merged = std::fs::read(d.join("m.tally")).unwrap();
    assert!(
        all == merged,
        "3 merged reweighted shards differ from one run"
    );

    let o = trace(
        d,
        "all.tally",
        &["--photons", "12000", "--reweight", "0.7..1.3:5"],
    );
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("all.tally") && e.contains("--reweight"), "{e}");
    let o = trace(d, "all.tally", &["--photons", "12000"]);
    assert!(!o.status.success());
}

/// Poly, a scene without particles and Percus–Yevick dependent scattering
/// are refused with the reason, and a bad grid names the fix.
#[test]
fn what_reweighting_cannot_do_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene = reference_scene();
    let s = scene.to_str().unwrap();
    let o = stokes(
        &[
            "trace",
            s,
            "--mode",
            "poly",
            "--reweight",
            "0.8..1.2:5",
            "-o",
            "p.tally",
        ],
        d,
    );
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("mono mode only") && e.contains("--mode mono"),
        "{e}"
    );
    assert!(!d.join("p.tally").exists());

    let o = stokes(
        &["trace", s, "--reweight", "1.2..0.8:5", "-o", "q.tally"],
        d,
    );
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("increasing") && e.contains("A..B:N"), "{e}");

    let text = std::fs::read_to_string(&scene).unwrap().replace(
        "kind = \"particles\"",
        "kind = \"particles\"\ndependent_scattering = \"percus-yevick\"",
    );
    let eem = scene.with_file_name("white-led-eem.csv");
    std::fs::copy(eem, d.join("white-led-eem.csv")).unwrap();
    std::fs::write(d.join("py.toml"), text).unwrap();
    ok(stokes(&["spectra", "py.toml", "-o", "py.spectra"], d));
    let o = stokes(
        &[
            "trace",
            "py.toml",
            "--geometry",
            "analytic",
            "--mode",
            "mono",
            "--photons",
            "100",
            "--reweight",
            "0.8..1.2:5",
            "-o",
            "py.tally",
        ],
        d,
    );
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("Percus–Yevick") && e.contains("directly"), "{e}");
}
