//! `stokes color` on our own `spectra.csv`: the power column gives back the
//! run's top-face colour exactly, the photon columns only with `--unit
//! photons`, and the ambiguous cases are refused (exit 2) with the fix.
//! (The same against colour-science: tests/python/test_spectra_csv_color.py.)

use std::path::Path;

mod common;

use common::{stokes, TINY};

fn color(csv: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["color", csv.to_str().unwrap()];
    args.extend_from_slice(extra);
    stokes(args)
}

fn json(o: &std::process::Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

fn f(v: &serde_json::Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or_else(|| panic!("{k}: {}", v[k]))
}

#[test]
fn spectra_csv_through_stokes_color_gives_the_runs_colour() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("tiny.toml");
    std::fs::write(&scene, TINY).unwrap();
    let out = dir.path().join("run");
    let o = stokes([
        "run",
        scene.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--photons",
        "6000",
        "-q",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    let top = &m["top"];
    let csv = out.join("spectra.csv");

    // The power column and the photon column with its unit: the run's colour,
    // to the CSV's 10 significant digits.
    for extra in [
        &["--column", "top_w_per_nm"][..],
        &["--column", "top_w_per_nm", "--unit", "power"][..],
        &["--column", "top", "--unit", "photons"][..],
    ] {
        let c = json(&color(&csv, extra));
        for k in ["x", "y", "u_prime", "v_prime"] {
            assert!((f(&c, k) - f(top, k)).abs() < 1e-8, "{extra:?} {k}");
        }
        for k in ["cct_k", "ler_lm_per_w", "ra", "r9", "tm30_rf", "tm30_rg"] {
            assert!(
                (f(&c, k) / f(top, k) - 1.0).abs() < 1e-7,
                "{extra:?} {k}: {} vs {}",
                c[k],
                top[k]
            );
        }
    }
    // Photons taken as power: too warm (photons overweight long wavelengths).
    let wrong = json(&color(&csv, &["--column", "top", "--unit", "power"]));
    assert!(
        f(&wrong, "cct_k") < f(top, "cct_k") - 100.0,
        "{}",
        wrong["cct_k"]
    );
    assert_eq!(wrong["unit"], "power");

    // Refused, with the fix in the message.
    for (extra, needle) in [
        (&[][..], "--column"),
        (&["--column", "top"][..], "--unit"),
        (
            &["--column", "top_w_per_nm", "--unit", "photons"][..],
            "is a power",
        ),
        (&["--column", "nope"][..], "`top_w_per_nm`"),
    ] {
        let o = color(&csv, extra);
        assert_eq!(o.status.code(), Some(2), "{extra:?}");
        assert!(o.stdout.is_empty());
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(
            e.contains(needle) && e.contains("spectra.csv"),
            "{extra:?}: {e}"
        );
    }
}

#[test]
fn a_bad_row_of_a_many_column_file_names_its_line() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("s.csv");
    std::fs::write(
        &p,
        "# c\nwavelength_nm,a_w_per_nm,b\n400,1,2\n450,1\n500,1,2\n",
    )
    .unwrap();
    let o = color(&p, &["--column", "a_w_per_nm"]);
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains(&format!("{}:4:", p.display())), "{e}");
    // A bad value keeps its line number through the column cut.
    std::fs::write(
        &p,
        "wavelength_nm,a_w_per_nm,b\n400,1,2\n450,-1,2\n500,1,2\n",
    )
    .unwrap();
    let e = String::from_utf8_lossy(&color(&p, &["--column", "a_w_per_nm"]).stderr).into_owned();
    assert!(e.contains(&format!("{}:3:", p.display())), "{e}");
}
