//! End-to-end tests of `stokes spectra` in temp dirs: the reference scene
//! round trip through `--show`, `--concentration`, bad EEM files (exit 2,
//! file and line named, no output written) and damaged `.spectra` files.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use medium::optics::decode;

fn stokes(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stokes"))
        .args(args)
        .output()
        .expect("run stokes")
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn reference_scene() -> PathBuf {
    root().join("data/scenes/white-led.toml")
}

/// The reference scene in `dir`, with its EEM replaced by `eem_text`.
fn scene_with_eem(dir: &Path, eem_text: &str) -> PathBuf {
    let scene = std::fs::read_to_string(reference_scene()).unwrap();
    assert!(scene.contains("fluorescence = { eem = \"white-led-eem.csv\" }"));
    std::fs::write(dir.join("bad-eem.csv"), eem_text).unwrap();
    let p = dir.join("scene.toml");
    std::fs::write(&p, scene.replace("white-led-eem.csv", "bad-eem.csv")).unwrap();
    p
}

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn reference_scene_round_trips_through_show() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ref.spectra");
    let o = stokes(&[
        "spectra",
        reference_scene().to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    let (_, err) = text(&o);
    assert!(o.status.success(), "{err}");
    // Only the output is left (the temporary file was renamed).
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("ref.spectra")]);

    let file = decode(&std::fs::read(&out).unwrap()).unwrap();
    let o = &file.optics;
    assert_eq!(file.provenance.scene_name, "white-led");
    assert_eq!(o.grid.len(), 81);
    assert!((o.source_photon_pdf.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    // Mean photon energy of a 450 nm line: h c / 450 nm within the line's width.
    let e450 = 6.626_070_15e-34 * 299_792_458.0 / 450e-9;
    assert!((o.source_mean_photon_energy_j / e450 - 1.0).abs() < 2e-3);
    assert_eq!(o.components.len(), 1);
    let c = &o.components[0];
    let f = c.fluorescence.as_ref().unwrap();
    let n = o.grid.len();
    for k in 0..n {
        if f.quantum_yield[k] > 0.0 {
            let s: f64 = f.emission_pdf[k * n..(k + 1) * n].iter().sum();
            assert!((s - 1.0).abs() < 1e-12);
        }
    }
    let mu_s = c.extinction.mu_s_per_mm();

    let show = stokes(&["spectra", "--show", out.to_str().unwrap()]);
    let (s, err) = text(&show);
    assert!(show.status.success(), "{err}");
    assert!(s.contains("grid: 81 bins, 380–780 nm"), "{s}");
    assert!(s.contains("scene: white-led"), "{s}");
    assert!(s.contains("tabulated Mie"), "{s}");
    // The μ_s printed for 450 nm is the one in the file.
    let line = s
        .lines()
        .find(|l| l.trim_start().starts_with("450 "))
        .expect("a 450 nm line");
    let printed: f64 = line.split_whitespace().nth(1).unwrap().parse().unwrap();
    assert!((printed - mu_s[14]).abs() < 1e-4, "{line} vs {}", mu_s[14]);
    // Outside the absorption band (k = 0 beyond 540 nm) μ_a is shown as an
    // exact zero, not as the rounding of σ_ext − σ_sca.
    let line = s
        .lines()
        .find(|l| l.trim_start().starts_with("550 "))
        .expect("a 550 nm line");
    let mu_a: f64 = line.split_whitespace().nth(2).unwrap().parse().unwrap();
    assert_eq!(mu_a, 0.0, "{line}");
}

#[test]
fn concentration_sets_the_volume_fraction() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("c.spectra");
    let o = stokes(&[
        "spectra",
        reference_scene().to_str().unwrap(),
        "--concentration",
        "0.05",
        "--set",
        "cap.components.0.phase=\"henyey-greenstein\"",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o).1);
    let file = decode(&std::fs::read(&out).unwrap()).unwrap();
    match &file.optics.components[0].extinction {
        medium::Extinction::Particles {
            volume_fraction, ..
        } => assert_eq!(*volume_fraction, 0.05),
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        file.optics.components[0].phase[0],
        medium::PhaseFunction::HenyeyGreenstein { .. }
    ));
}

fn eem_header() -> String {
    let cols: Vec<String> = (0..81).map(|i| (380 + 5 * i).to_string()).collect();
    format!("excitation_nm,{}\n", cols.join(","))
}

/// A row at λx with a flat emission of `v` per nm from `from_nm` on.
fn flat_row(lx: u32, from_nm: u32, v: f64) -> String {
    let vals: Vec<String> = (0..81)
        .map(|i| {
            if 380 + 5 * i >= from_nm {
                v.to_string()
            } else {
                "0".into()
            }
        })
        .collect();
    format!("{lx},{}\n", vals.join(","))
}

fn expect_refused(eem: &str, line: usize, words: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let scene = scene_with_eem(dir.path(), eem);
    let out = dir.path().join("x.spectra");
    let o = stokes(&[
        "spectra",
        scene.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!("bad-eem.csv:{line}:")),
        "no file:line in: {err}"
    );
    for w in words {
        assert!(err.contains(w), "`{w}` missing in: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
    assert!(!out.exists(), "a refused run must not write output");
}

#[test]
fn bad_eems_exit_2_naming_file_and_line() {
    // Yield > 1: 1/200 per nm over 380–780 nm = 2 photons per photon.
    let mut y = eem_header();
    for lx in (380..=540).step_by(5) {
        y += &flat_row(lx, lx, if lx == 450 { 0.005 } else { 0.001 });
    }
    expect_refused(&y, 16, &["yield", "> 1"]);
    // Emission below the excitation wavelength (row 3 = line 4 starts at 380 nm).
    let mut s = eem_header();
    for lx in (380..=540).step_by(5) {
        s += &flat_row(lx, if lx == 390 { 380 } else { lx }, 0.001);
    }
    expect_refused(&s, 4, &["below the excitation", "anti_stokes"]);
    // A negative value.
    let mut ng = eem_header();
    for lx in (380..=540).step_by(5) {
        ng += &flat_row(lx, lx, if lx == 400 { -0.001 } else { 0.001 });
    }
    expect_refused(&ng, 6, &["negative"]);
    // Excitation rows that miss the absorption band (only 500–540 nm).
    let mut m = eem_header();
    for lx in (500..=540).step_by(5) {
        m += &flat_row(lx, lx, 0.001);
    }
    expect_refused(&m, 2, &["absorbs", "add excitation rows"]);
}

#[test]
fn damaged_spectra_files_are_refused_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ref.spectra");
    let scene = reference_scene();
    let o = stokes(&[
        "spectra",
        scene.to_str().unwrap(),
        "--set",
        "cap.components.0.phase=\"henyey-greenstein\"",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o).1);
    let bytes = std::fs::read(&out).unwrap();
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "foreign",
            b"PK\x03\x04 not ours at all, a zip file perhaps".to_vec(),
            "not a stokes .spectra file",
        ),
        ("truncated", bytes[..bytes.len() / 2].to_vec(), "truncated"),
        (
            "corrupt",
            {
                let mut b = bytes.clone();
                let i = b.len() - 100;
                b[i] ^= 0x55;
                b
            },
            "checksum",
        ),
    ];
    for (name, b, want) in cases {
        let p = dir.path().join(format!("{name}.spectra"));
        std::fs::write(&p, b).unwrap();
        let o = stokes(&["spectra", "--show", p.to_str().unwrap()]);
        let (_, err) = text(&o);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert!(
            err.contains(want) && err.contains(&format!("{name}.spectra")),
            "{name}: {err}"
        );
    }
}

#[test]
fn scene_errors_name_file_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.spectra");
    let scene = reference_scene();
    let o = stokes(&[
        "spectra",
        scene.to_str().unwrap(),
        "--set",
        "cap.components.0.dependent_scattering=\"magic\"",
        "-o",
        out.to_str().unwrap(),
    ]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("white-led.toml") && err.contains("dependent_scattering"),
        "{err}"
    );
    let o = stokes(&[
        "spectra",
        scene.to_str().unwrap(),
        "--set",
        "cap.components.0.fluorescence={ emission = 1.0, quantum_yield = 1.2 }",
        "-o",
        out.to_str().unwrap(),
    ]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("quantum_yield") && err.contains("exceeds 1"),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn histogram_sizes_and_percus_yevick_through_the_cli() {
    let dir = tempfile::tempdir().unwrap();
    let scene = std::fs::read_to_string(reference_scene()).unwrap();
    let eem = root().join("data/scenes/white-led-eem.csv");
    let scene = scene
        .replace(
            "diameter_um = 15.0",
            "size = { histogram = \"sizes.csv\" }\ndependent_scattering = \"percus-yevick\"",
        )
        .replace(
            "\"white-led-eem.csv\"",
            &format!("{:?}", eem.to_str().unwrap()),
        );
    let p = dir.path().join("s.toml");
    std::fs::write(&p, scene).unwrap();
    std::fs::write(
        dir.path().join("sizes.csv"),
        "diameter_um,weight\n12,1\n15,2\n18,1\n",
    )
    .unwrap();
    let out = dir.path().join("h.spectra");
    let o = stokes(&[
        "spectra",
        p.to_str().unwrap(),
        "--set",
        "grid.step_nm=50",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o).1);
    let file = decode(&std::fs::read(&out).unwrap()).unwrap();
    match &file.optics.components[0].extinction {
        medium::Extinction::Particles {
            structure_factor_volume_fraction,
            mean_particle_volume_mm3,
            ..
        } => {
            assert_eq!(*structure_factor_volume_fraction, Some(0.12));
            // V̄ = π/6 (12³ + 2·15³ + 18³)/4 µm³.
            let v = std::f64::consts::PI / 6.0 * (1728.0 + 2.0 * 3375.0 + 5832.0) / 4.0 * 1e-9;
            assert!((mean_particle_volume_mm3 / v - 1.0).abs() < 1e-12);
        }
        other => panic!("{other:?}"),
    }
    let show = stokes(&["spectra", "--show", out.to_str().unwrap()]);
    assert!(
        text(&show).0.contains("Percus–Yevick: at f = 0.12"),
        "{}",
        text(&show).0
    );

    // A bad histogram row is named by file and line.
    std::fs::write(
        dir.path().join("sizes.csv"),
        "diameter_um,weight\n12,1\n15,-2\n",
    )
    .unwrap();
    let o = stokes(&[
        "spectra",
        p.to_str().unwrap(),
        "--set",
        "grid.step_nm=50",
        "-o",
        out.to_str().unwrap(),
    ]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("sizes.csv:3:") && err.contains("weight"),
        "{err}"
    );
}
