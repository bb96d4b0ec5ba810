//! End-to-end tests of `stokes color` in temp dirs (the Python cross-checks
//! against colour-science are in tests/python/test_color.py).

use std::path::Path;
use std::process::Command;

fn stokes(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_stokes"))
        .args(args)
        .output()
        .expect("run stokes")
}

/// Planck's law, relative (any constant factor cancels in colorimetry).
fn planck(lambda_nm: f64, t_k: f64) -> f64 {
    let c2 = 6.626_070_15e-34 * 299_792_458.0 / 1.380_649e-23; // m K
    let l = lambda_nm * 1e-9;
    1.0 / (l.powi(5) * ((c2 / (l * t_k)).exp() - 1.0))
}

fn write_blackbody(path: &Path, t_k: f64) {
    let mut s = String::from("wavelength_nm,value\n");
    for l in 360..=830 {
        s.push_str(&format!("{l},{:.12e}\n", planck(l as f64, t_k) * 1e-15));
    }
    std::fs::write(path, s).unwrap();
}

#[test]
fn a_blackbody_has_its_own_temperature_zero_duv_and_ra_100() {
    let dir = tempfile::tempdir().unwrap();
    for t in [2000.0, 2856.0, 4500.0] {
        let p = dir.path().join(format!("bb{t}.csv"));
        write_blackbody(&p, t);
        let out = stokes(&["color", p.to_str().unwrap()]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let cct = v["cct_k"].as_f64().unwrap();
        // the locus is built from the same Planck law on the same 1 nm CMF knots;
        // our bin integration of the sampled spectrum moves it by < 0.01 %
        assert!((cct / t - 1.0).abs() < 1e-4, "{t}: {cct}");
        assert!(v["duv"].as_f64().unwrap().abs() < 1e-5, "{t}: {}", v["duv"]);
        // a blackbody below 5000 K is its own CIE 13.3 reference
        assert!(
            (v["ra"].as_f64().unwrap() - 100.0).abs() < 0.1,
            "{t}: {}",
            v["ra"]
        );
        assert!(
            (v["r9"].as_f64().unwrap() - 100.0).abs() < 0.3,
            "{t}: {}",
            v["r9"]
        );
        assert_eq!(v["r"].as_array().unwrap().len(), 14);
        // The labelled form holds the same values under R1 … R14.
        let labelled = v["r_labelled"].as_object().unwrap();
        assert_eq!(labelled.len(), 14);
        for (i, r) in v["r"].as_array().unwrap().iter().enumerate() {
            assert_eq!(&labelled[&format!("R{}", i + 1)], r);
        }
        assert_eq!(labelled["R9"], v["r9"]);
        assert!((v["Y"].as_f64().unwrap() - 100.0).abs() < 1e-9);
        // Robertson agrees with Ohno to its table's interpolation accuracy
        assert!((v["cct_robertson_k"].as_f64().unwrap() / t - 1.0).abs() < 2e-3);
    }
}

#[test]
fn bad_csv_exits_2_with_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.csv");
    std::fs::write(&p, "wavelength_nm,value\n400,1\n450,1\n440,1\n").unwrap();
    let out = stokes(&["color", p.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(out.stdout.is_empty());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(&format!("{}:4:", p.display())), "{err}");
    assert!(err.contains("strictly increase"), "{err}");

    let out = stokes(&["color", p.to_str().unwrap(), "--grid", "780:380:5"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("min_nm"));
}
