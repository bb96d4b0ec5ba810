//! End-to-end tests of `stokes mie`: its JSON equals the library's numbers,
//! and both argument forms agree.

use std::process::Command;

use medium::complex::C64;

fn stokes_json(args: &[&str]) -> serde_json::Value {
    let o = Command::new(env!("CARGO_BIN_EXE_stokes"))
        .args(args)
        .output()
        .expect("run stokes");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).expect("JSON on stdout")
}

#[test]
fn mie_json_matches_the_library() {
    let v = stokes_json(&[
        "mie",
        "--x",
        "30",
        "--m-re",
        "1.3333333333333333",
        "--m-im",
        "0.001",
    ]);
    let c = medium::mie::mie(30.0, C64::new(1.3333333333333333, 0.001)).unwrap();
    let e = c.efficiencies();
    for (k, want) in [
        ("qext", e.qext),
        ("qsca", e.qsca),
        ("qabs", e.qabs),
        ("qback", e.qback),
        ("g", e.g),
        ("x", 30.0),
    ] {
        let got = v[k].as_f64().unwrap();
        assert!(
            (got - want).abs() <= 1e-15 * want.abs().max(1.0),
            "{k}: {got} vs {want}"
        );
    }
    let phase = v["phase"].as_array().unwrap();
    let angles: Vec<f64> = phase.iter().map(|p| p[0].as_f64().unwrap()).collect();
    assert_eq!(
        angles,
        vec![0.0, 1.0, 5.0, 10.0, 30.0, 60.0, 90.0, 120.0, 150.0, 180.0]
    );
    for p in phase {
        let (t, got) = (p[0].as_f64().unwrap(), p[1].as_f64().unwrap());
        let want = c.phase_function(t.to_radians().cos(), e.qsca);
        assert!((got / want - 1.0).abs() < 1e-14, "θ={t}: {got} vs {want}");
    }
}

/// qabs = qext − qsca: for a real index the difference is rounding noise
/// (4.4·10⁻¹⁶ at x = 5, m = 1.33) and must print as an exact zero.
#[test]
fn a_non_absorbing_sphere_absorbs_exactly_nothing() {
    for x in ["1", "5", "10", "30"] {
        let v = stokes_json(&["mie", "--x", x, "--m-re", "1.33"]);
        assert_eq!(v["qabs"].as_f64(), Some(0.0), "x = {x}: {v}");
        assert!(v["qext"].as_f64().unwrap() > 0.0);
    }
}

#[test]
fn physical_and_dimensionless_forms_agree() {
    // 15 µm, n = 2.0 + 2e-4 i in n = 1.5 at 450 nm: x = π·15000·1.5/450, m = (2.0 + 2e-4 i)/1.5.
    let a = stokes_json(&[
        "mie",
        "--diameter-um",
        "15",
        "--n-particle",
        "2.0",
        "--k",
        "2e-4",
        "--n-medium",
        "1.5",
        "--wavelength-nm",
        "450",
        "--angles",
        "0,90",
    ]);
    let x = std::f64::consts::PI * 15000.0 * 1.5 / 450.0;
    let b = stokes_json(&[
        "mie",
        "--x",
        &x.to_string(),
        "--m-re",
        &(2.0f64 / 1.5).to_string(),
        "--m-im",
        &(2e-4f64 / 1.5).to_string(),
        "--angles",
        "0,90",
    ]);
    for k in ["qext", "qsca", "g"] {
        let (p, q) = (a[k].as_f64().unwrap(), b[k].as_f64().unwrap());
        assert!((p - q).abs() < 1e-12 * p.abs(), "{k}: {p} vs {q}");
    }
    // Q_sca ≈ 2.1 for this sphere (x ≈ 157, m = 1.33: near the large-sphere limit 2 with its ripple).
    assert!((a["qsca"].as_f64().unwrap() - 2.1).abs() < 0.1);
}

#[test]
fn contradictory_arguments_exit_2() {
    let o = Command::new(env!("CARGO_BIN_EXE_stokes"))
        .args(["mie", "--x", "1", "--m-re", "1.5", "--diameter-um", "2"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not both"));
    let o = Command::new(env!("CARGO_BIN_EXE_stokes"))
        .args(["mie", "--x", "1", "--m-re", "-1.5"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
}
