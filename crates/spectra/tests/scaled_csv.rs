//! Relative CSV spectra and their `scale` (docs/reference.md, "Spectra").

use std::path::{Path, PathBuf};

use serde::Deserialize;
use spectra::{SpectrumSpec, ValueRules, WavelengthGrid};

#[derive(Debug, Deserialize)]
struct Doc {
    s: SpectrumSpec,
}

fn parse(t: &str) -> Result<SpectrumSpec, String> {
    toml::from_str::<Doc>(t)
        .map(|d| d.s)
        .map_err(|e| e.to_string())
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("spectra-scaled-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The analytic k band of the reference scene, written as a relative CSV
/// at 0.5 nm (peak 1), then scaled to 1.8e-3 at 455 nm: the bin averages on
/// the 5 nm grid agree with the exact Gaussian's within the resampling error
/// of linear interpolation, |f''| h²/8 ≤ peak · h² / (8 σ²) at h = 0.5 nm.
#[test]
fn a_scaled_relative_gaussian_matches_the_analytic_one() {
    let d = dir("gauss");
    let sigma = 60.0 / (2.0 * (2.0 * 2f64.ln()).sqrt());
    let mut csv = String::from("# relative shape\nwavelength_nm,relative\n");
    for i in 0..=320 {
        let l = 380.0 + 0.5 * i as f64;
        let v = 37.0 * (-(l - 455.0) * (l - 455.0) / (2.0 * sigma * sigma)).exp();
        csv += &format!("{l},{v}\n");
    }
    std::fs::write(d.join("k.csv"), csv).unwrap();
    let g = WavelengthGrid::uniform(380.0, 780.0, 5.0).unwrap();
    let scaled = parse("s = { csv = \"k.csv\", scale = { at_nm = 455, k = 1.8e-3 } }").unwrap();
    let got = scaled
        .resolve(&d, &g, "k", ValueRules::non_negative().zero_extend())
        .unwrap();
    let exact = parse(
        "s = { gaussian = { peak_nm = 455, fwhm_nm = 60, peak = 1.8e-3, min_nm = 380, max_nm = 540 } }",
    )
    .unwrap()
    .resolve(Path::new("."), &g, "k", ValueRules::non_negative())
    .unwrap();
    let tol = 1.8e-3 * 0.25 / (8.0 * sigma * sigma);
    for (i, (a, b)) in got.iter().zip(&exact).enumerate() {
        assert!(
            (a - b).abs() <= tol + 1e-18,
            "bin {i}: {a} vs {b} (tol {tol})"
        );
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_relative_csv_without_scale_is_refused_where_the_scale_matters() {
    let d = dir("refuse");
    std::fs::write(
        d.join("shape.csv"),
        "wavelength_nm,relative\n380,0.5\n455,1\n540,0\n780,0\n",
    )
    .unwrap();
    let g = WavelengthGrid::uniform(380.0, 780.0, 5.0).unwrap();
    let e = SpectrumSpec::File("shape.csv".into())
        .resolve(&d, &g, "cap.components[0].k", ValueRules::non_negative())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("cap.components[0].k") && e.contains("relative") && e.contains("scale"),
        "{e}"
    );
    // An emission spectrum needs no scale: only its shape matters.
    let em = SpectrumSpec::File("shape.csv".into())
        .resolve(&d, &g, "emission", ValueRules::emission())
        .unwrap();
    assert!(em[15] > 0.9 && em[15] <= 1.0);
    // scale outside the data, or where the shape is zero
    let e = parse("s = { csv = \"shape.csv\", scale = { at_nm = 800, value = 1e-3 } }")
        .unwrap()
        .resolve(&d, &g, "k", ValueRules::non_negative())
        .unwrap_err()
        .to_string();
    assert!(e.contains("scale.at_nm = 800"), "{e}");
    let e = parse("s = { csv = \"shape.csv\", scale = { at_nm = 600, value = 1e-3 } }")
        .unwrap()
        .resolve(&d, &g, "k", ValueRules::non_negative())
        .unwrap_err()
        .to_string();
    assert!(e.contains("is zero at scale.at_nm = 600"), "{e}");
    // a quantum yield scaled above 1 is refused
    let e = parse("s = { csv = \"shape.csv\", scale = { at_nm = 455, value = 1.2 } }")
        .unwrap()
        .resolve(&d, &g, "quantum_yield", ValueRules::quantum_yield())
        .unwrap_err()
        .to_string();
    assert!(e.contains("exceeds 1"), "{e}");
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn csv_form_keys_are_checked() {
    assert!(parse("s = { scale = { at_nm = 455, value = 1 } }")
        .unwrap_err()
        .contains("needs the file"));
    assert!(parse("s = { csv = \"a.csv\", scal = 1 }")
        .unwrap_err()
        .contains("unexpected key `scal`"));
    assert!(parse("s = { csv = \"a.csv\", scale = { at = 455, value = 1 } }").is_err());
    let s = parse("s = { csv = \"a.csv\" }").unwrap();
    assert_eq!(
        s,
        SpectrumSpec::Csv(spectra::spec::CsvSpec {
            csv: "a.csv".into(),
            scale: None
        })
    );
}
