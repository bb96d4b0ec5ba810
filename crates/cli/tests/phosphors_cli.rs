//! Phosphors as vendors describe them (docs/physics.md "Phosphors from
//! datasheets"), end to end through the `stokes` binary:
//! - a relative CSV of the reference Gaussian k with its `scale` traces to
//!   the metrics of the analytic Gaussian (the resampling of the CSV itself
//!   is checked in crates/spectra/tests/scaled_csv.rs);
//! - thermal quenching at 150 °C against 25 °C loses the converted light
//!   the Struck–Fonger factor says, and shows it as heat;
//! - `optimize --target-x/--target-y` recovers the k scale of a synthetic
//!   measured sample; two volume fractions reach a target CCT on the
//!   Planckian locus in at most 30 traces;
//! - bad datasheet input is refused with the key and the fix.

mod common;

use std::path::{Path, PathBuf};

use common::{ok, refused, stokes};

fn phosphors_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/phosphors")
}

/// A monodisperse particle cap (fast Mie) with component lines `comp`;
/// `extra` is appended (e.g. an `[operating]` table).
fn particle_scene(comps: &str, extra: &str) -> String {
    format!(
        r#"
name = "phosphor-test"
[grid]
min_nm = 380
max_nm = 780
step_nm = 10
[source]
shape = "square"
size_mm = [1.0, 1.0]
emission = "lambertian"
spectrum = {{ gaussian = {{ peak_nm = 450, fwhm_nm = 20 }} }}
power_w = 1.0
[die]
size_mm = [1.0, 1.0]
reflectance = 0.6
[cap]
shape = "cylinder"
radius_mm = 1.25
height_mm = 0.25
gap_mm = 0.005
index = 1.5
{comps}
[tally]
pixels = 8
angle_bins = 6
[run]
photons = 10000
seed = 5
{extra}
"#
    )
}

fn yag_component(k: &str, fraction: f64) -> String {
    format!(
        r#"
[[cap.components]]
kind = "particles"
diameter_um = 15.0
index = 1.83
k = {k}
volume_fraction = {fraction}
fluorescence = {{ emission = "{}", quantum_yield = 0.95 }}
"#,
        phosphors_dir().join("yag-emission.csv").display()
    )
}

fn run(dir: &Path, name: &str, scene: &str, photons: &str) -> serde_json::Value {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, scene).unwrap();
    let out = dir.join(name);
    ok(stokes([
        "run",
        path.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--photons",
        photons,
    ]));
    serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap()
}

fn num(m: &serde_json::Value, group: &str, key: &str) -> f64 {
    m[group][key]
        .as_f64()
        .unwrap_or_else(|| panic!("{group}.{key}: {}", m[group][key]))
}

/// Done 1: today's Gaussian k as a relative CSV (peak 1, 1 nm samples)
/// with `scale = { at_nm = 455, k = 1.8e-3 }` gives the analytic scene's
/// metrics within 2σ of their difference (same seed: the two traces differ
/// only by the resampling of the CSV).
#[test]
fn a_relative_gaussian_k_with_its_scale_traces_like_the_analytic_one() {
    let dir = tempfile::tempdir().unwrap();
    let sigma = 60.0 / (2.0 * (2.0 * 2f64.ln()).sqrt());
    let mut csv = String::from("# the reference k band, relative\nwavelength_nm,relative\n");
    for l in 380..=540 {
        let d = l as f64 - 455.0;
        csv += &format!("{l},{}\n", (-d * d / (2.0 * sigma * sigma)).exp());
    }
    let shape = dir.path().join("k-shape.csv");
    std::fs::write(&shape, csv).unwrap();
    let analytic = run(
        dir.path(),
        "analytic",
        &particle_scene(
            &yag_component(
                "{ gaussian = { peak_nm = 455, fwhm_nm = 60, peak = 1.8e-3, min_nm = 380, max_nm = 540 } }",
                0.12,
            ),
            "",
        ),
        "10000",
    );
    let scaled = run(
        dir.path(),
        "scaled",
        &particle_scene(
            &yag_component(
                &format!(
                    "{{ csv = \"{}\", scale = {{ at_nm = 455, k = 1.8e-3 }} }}",
                    shape.display()
                ),
                0.12,
            ),
            "",
        ),
        "10000",
    );
    for (g, k) in [
        ("top", "x"),
        ("top", "y"),
        ("top", "luminous_lm"),
        ("center", "d"),
        ("buckets", "exit.top"),
        ("buckets", "absorbed.medium"),
    ] {
        let (a, b) = (num(&analytic, g, k), num(&scaled, g, k));
        let s = num(&analytic, g, &format!("{k}_stderr")).hypot(num(
            &scaled,
            g,
            &format!("{k}_stderr"),
        ));
        assert!(
            (a - b).abs() <= 2.0 * s,
            "{g}.{k}: analytic {a} vs scaled CSV {b} (2σ = {})",
            2.0 * s
        );
    }
}

/// Done 2: a fluorescent slab whose emission (above 600 nm) it does not
/// absorb, so every converted photon is emitted once: the converted light
/// leaving it at 150 °C over that at 25 °C is the ratio of the quenching
/// factors, within 3σ (binomial errors of the two counts); the lost light
/// is heat (absorbed.medium grows) and the Stokes loss falls with it.
#[test]
fn quenching_at_150_c_loses_the_converted_light_the_formula_says() {
    let dir = tempfile::tempdir().unwrap();
    let slab = |t_c: f64| {
        format!(
            r#"
name = "quench"
[grid]
min_nm = 380
max_nm = 780
step_nm = 10
[source]
shape = "square"
size_mm = [1.0, 1.0]
emission = "lambertian"
spectrum = {{ gaussian = {{ peak_nm = 450, fwhm_nm = 20 }} }}
power_w = 1.0
[cap]
shape = "cylinder"
radius_mm = 1.25
height_mm = 0.25
gap_mm = 0.005
index = 1.5
[[cap.components]]
kind = "bulk"
scattering_per_mm = 5.0
absorption_per_mm = {{ gaussian = {{ peak_nm = 450, fwhm_nm = 40, peak = 6.0, max_nm = 560 }} }}
fluorescence = {{ emission = {{ gaussian = {{ peak_nm = 650, fwhm_nm = 40, min_nm = 600 }} }}, quantum_yield = 0.9, quenching = {{ activation_ev = 0.35, rate = 3.0e3 }} }}
[operating]
temperature_c = {t_c}
[tally]
pixels = 8
angle_bins = 6
[run]
photons = 40000
seed = 11
"#
        )
    };
    let converted = |name: &str| -> (f64, f64) {
        let text = std::fs::read_to_string(dir.path().join(name).join("spectra.csv")).unwrap();
        let mut c = 0.0;
        for line in text.lines().skip(1) {
            let v: Vec<f64> = line.split(',').map(|f| f.parse().unwrap()).collect();
            if v[0] >= 600.0 {
                c += (v[1] + v[2] + v[3]) * 10.0; // photons per nm × 10 nm bins
            }
        }
        (c, (c * (1.0 - c) / 40000.0).sqrt())
    };
    let cold = run(dir.path(), "c25", &slab(25.0), "40000");
    let hot = run(dir.path(), "c150", &slab(150.0), "40000");
    let ((c25, s25), (c150, s150)) = (converted("c25"), converted("c150"));
    let kb = 8.617_333_262e-5;
    let f = |t_c: f64| 1.0 / (1.0 + 3.0e3 * (-0.35 / (kb * (t_c + 273.15))).exp());
    let expect = f(150.0) / f(25.0);
    let ratio = c150 / c25;
    let s_ratio = ratio * ((s25 / c25).powi(2) + (s150 / c150).powi(2)).sqrt();
    assert!(
        (ratio - expect).abs() <= 3.0 * s_ratio,
        "converted light 150 °C / 25 °C = {ratio} ± {s_ratio}, Struck–Fonger {expect}"
    );
    assert!(expect < 0.85, "the test must see a loss: {expect}");
    let heat = |m: &serde_json::Value| num(m, "buckets", "absorbed.medium");
    let heat_s = |m: &serde_json::Value| num(m, "buckets", "absorbed.medium_stderr");
    assert!(
        heat(&hot) - heat(&cold) > 3.0 * heat_s(&hot).hypot(heat_s(&cold)),
        "heat {} -> {}",
        heat(&cold),
        heat(&hot)
    );
    assert!(num(&hot, "power", "stokes_loss_w") < num(&cold, "power", "stokes_loss_w"));
}

/// Done 4: a synthetic "measured" sample made at k scale 1.8e-3 (at
/// 455 nm); `optimize --target-x/--target-y` from the range 1.0e-3 …
/// 3.0e-3 (started wrong) recovers it within 3 standard errors of its
/// answer. The sample is traced with the evaluations' seed and photons
/// (common random numbers), so the answer's error is the whole error.
#[test]
fn optimize_target_xy_recovers_the_k_scale_of_a_measured_sample() {
    let dir = tempfile::tempdir().unwrap();
    let k = format!(
        "{{ csv = \"{}\", scale = {{ at_nm = 455, value = 1.8e-3 }} }}",
        phosphors_dir().join("yag-absorption.csv").display()
    );
    let scene = particle_scene(&yag_component(&k, 0.08), "");
    let measured = run(dir.path(), "measured", &scene, "6000");
    let (x, y) = (num(&measured, "top", "x"), num(&measured, "top", "y"));
    let path = dir.path().join("sample.toml");
    // The model starts from a deliberately wrong scale.
    std::fs::write(&path, scene.replace("value = 1.8e-3", "value = 3.0e-3")).unwrap();
    let out = dir.path().join("cal");
    let o = ok(stokes([
        "optimize",
        path.to_str().unwrap(),
        "--param",
        "cap.components.0.k.scale.value",
        "--range",
        "1.0e-3..3.0e-3",
        "--target-x",
        &x.to_string(),
        "--target-y",
        &y.to_string(),
        "--photons",
        "6000",
        "--max-evals",
        "12",
        "-o",
        out.to_str().unwrap(),
        "--json",
    ]));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let a = &doc["answer"];
    let (s, e) = (a["x"].as_f64().unwrap(), a["x_stderr"].as_f64().unwrap());
    assert_eq!(a["method"], "fit", "{doc}");
    assert!(e > 0.0 && e < 2e-4, "the error {e} must resolve the scale");
    assert!(
        (s - 1.8e-3).abs() <= 3.0 * e,
        "recovered k scale {s} ± {e}, made with 1.8e-3"
    );
}

/// Two volume fractions (a garnet and a red nitride, monodisperse for
/// speed) to 3000 K on the Planckian locus: the answer's CCT and Duv are
/// the target's within the stopping rule (|Δu|, |Δv| ≤ tol-uv or the
/// noise) in at most 30 traces, and optimize.json reports the metrics there.
#[test]
fn two_volume_fractions_reach_a_warm_white_target() {
    let dir = tempfile::tempdir().unwrap();
    let p = phosphors_dir();
    let comps = format!(
        "{}\n[[cap.components]]\nkind = \"particles\"\ndiameter_um = 11.0\nindex = 2.1\n\
         k = {{ csv = \"{}\", scale = {{ at_nm = 455, k = 1.5e-3 }} }}\nvolume_fraction = 0.02\n\
         fluorescence = {{ emission = \"{}\", quantum_yield = 0.9 }}\n",
        yag_component(
            &format!(
                "{{ csv = \"{}\", scale = {{ at_nm = 455, k = 1.8e-3 }} }}",
                p.join("yag-absorption.csv").display()
            ),
            0.12
        ),
        p.join("casn-absorption.csv").display(),
        p.join("casn-emission.csv").display()
    );
    let path = dir.path().join("ww.toml");
    std::fs::write(&path, particle_scene(&comps, "")).unwrap();
    let out = dir.path().join("ww");
    let o = ok(stokes([
        "optimize",
        path.to_str().unwrap(),
        "--param",
        "cap.components.0.volume_fraction",
        "--range",
        "0.04..0.24",
        "--param",
        "cap.components.1.volume_fraction",
        "--range",
        "0.0..0.01",
        "--target-cct",
        "3000",
        "--photons",
        "5000",
        "-o",
        out.to_str().unwrap(),
        "--json",
    ]));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let a = &doc["answer"];
    let traces = a["traces"].as_u64().unwrap();
    assert!(traces <= 30, "{traces} traces");
    let stop = a["stop"].as_str().unwrap();
    assert!(stop == "converged" || stop == "noise_floor", "{doc}");
    let at = &doc["at_answer"];
    let (duv, duv_s) = (
        at["duv"].as_f64().unwrap(),
        at["duv_stderr"].as_f64().unwrap(),
    );
    // |Δv| ≤ max(tol, σ) bounds |Duv| near the locus; 1.5 for the u part.
    assert!(
        duv.abs() <= 1.5 * (5e-4f64).max(duv_s) + 1e-4,
        "Duv {duv} ± {duv_s}"
    );
    let (cct, cct_s) = (
        at["cct_k"].as_f64().unwrap(),
        at["cct_k_stderr"].as_f64().unwrap(),
    );
    assert!(
        (cct - 3000.0).abs() <= 3.0 * cct_s.max(25.0),
        "CCT {cct} ± {cct_s}"
    );
    for k in ["luminous_lm", "ra", "r9", "tm30_rf", "tm30_rg"] {
        assert!(
            at[k].as_f64().is_some() && at[&format!("{k}_stderr")].as_f64().is_some(),
            "{k}: {at}"
        );
    }
    assert!(a["stderr"][0].as_f64().unwrap() > 0.0 && a["stderr"][1].as_f64().unwrap() > 0.0);
}

/// Bad datasheet input is refused with the key and the fix.
/// The emission band at temperature (`fluorescence.thermal_shift`): in the
/// `.spectra` that `stokes spectra` writes, the emission of a band measured
/// at 25 °C (a Gaussian at 560 nm, 70 nm wide: its tails at the grid's ends
/// are 2·10⁻⁸ of its peak), run at 125 °C with 0.05 nm/K and 4·10⁻⁴ /K, has its
/// mean wavelength 5 nm to the red and its standard deviation 1.04 times as
/// large (to 0.01 nm and 10⁻³, the bin-centre moments of a 10 nm grid); at
/// 25 °C the key changes nothing.
#[test]
fn the_emission_band_shifts_and_broadens_with_temperature() {
    let dir = tempfile::tempdir().unwrap();
    let comp = |shift: &str| {
        format!(
            "[[cap.components]]\nkind = \"particles\"\ndiameter_um = 15.0\nindex = 1.83\n\
             k = {{ gaussian = {{ peak_nm = 455, fwhm_nm = 40, peak = 1.8e-3 }} }}\nvolume_fraction = 0.1\n\
             fluorescence = {{ emission = {{ gaussian = {{ peak_nm = 560, fwhm_nm = 70 }} }}, quantum_yield = 0.95{shift} }}\n"
        )
    };
    let shift = ", thermal_shift = { shift_nm_per_k = 0.05, broadening_per_k = 4e-4 }";
    // (mean, standard deviation) of the emission row excited at 450 nm
    let moments = |name: &str, shift: &str, t_c: f64| -> (f64, f64) {
        let path = dir.path().join(format!("{name}.toml"));
        std::fs::write(
            &path,
            particle_scene(&comp(shift), &format!("[operating]\ntemperature_c = {t_c}")),
        )
        .unwrap();
        let out = dir.path().join(format!("{name}.spectra"));
        ok(stokes([
            "spectra",
            path.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ]));
        let file = medium::optics::decode(&std::fs::read(&out).unwrap()).unwrap();
        let o = &file.optics;
        let n = o.grid.len();
        let k = o.grid.bin_of(450.0).unwrap();
        let row = &o.components[0].fluorescence.as_ref().unwrap().emission_pdf[k * n..(k + 1) * n];
        let l = o.grid.centers_nm();
        let mean: f64 = row.iter().zip(l).map(|(p, l)| p * l).sum();
        let var: f64 = row.iter().zip(l).map(|(p, l)| p * (l - mean).powi(2)).sum();
        (mean, var.sqrt())
    };
    let (m0, s0) = moments("cold", "", 25.0);
    let (m1, s1) = moments("cold-key", shift, 25.0);
    assert!(
        (m1 - m0).abs() < 1e-9 && (s1 - s0).abs() < 1e-9,
        "{m0} {s0} / {m1} {s1}"
    );
    let (m2, s2) = moments("hot", shift, 125.0);
    assert!((m2 - m0 - 5.0).abs() < 0.01, "mean {m2} vs {m0} + 5 nm");
    assert!((s2 / s0 - 1.04).abs() < 1e-3, "width ratio {}", s2 / s0);
    // Without the key, the emission does not depend on the temperature.
    let (m3, _) = moments("hot-nokey", "", 125.0);
    assert!((m3 - m0).abs() < 1e-9, "{m3} vs {m0}");
}

#[test]
fn bad_datasheet_input_names_the_key_and_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    let p = phosphors_dir();
    let abs = p.join("yag-absorption.csv").display().to_string();
    let em = p.join("yag-emission.csv").display().to_string();
    let check = |name: &str, comp: &str, extra: &str, needles: &[&str]| {
        let path = dir.path().join(format!("{name}.toml"));
        std::fs::write(&path, particle_scene(comp, extra)).unwrap();
        let out = dir.path().join(name);
        let o = stokes(["run", path.to_str().unwrap(), "-o", out.to_str().unwrap()]);
        refused(&o, needles);
        assert!(
            !out.join("metrics.json").exists(),
            "{name}: no output on refusal"
        );
    };
    let particles = |k: &str, size: &str, fl: &str| {
        format!(
            "[[cap.components]]\nkind = \"particles\"\n{size}\nindex = 1.83\nk = {k}\nvolume_fraction = 0.1\nfluorescence = {fl}\n"
        )
    };
    let good_k = format!("{{ csv = \"{abs}\", scale = {{ at_nm = 455, k = 1.8e-3 }} }}");
    let good_fl = format!("{{ emission = \"{em}\", quantum_yield = 0.95 }}");
    // relative spectrum without a scale
    check(
        "noscale",
        &particles(&format!("\"{abs}\""), "diameter_um = 15.0", &good_fl),
        "",
        &["cap.components[0].k", "relative", "scale = { at_nm"],
    );
    // an emission shift of 2 nm/K (a hundred times a garnet's)
    check(
        "shift",
        &particles(
            &good_k,
            "diameter_um = 15.0",
            &format!("{{ emission = \"{em}\", quantum_yield = 0.95, thermal_shift = {{ shift_nm_per_k = 2.0 }} }}"),
        ),
        "[operating]\ntemperature_c = 150.0",
        &["cap.components[0].fluorescence.thermal_shift", "shift_nm_per_k", "nm/K"],
    );
    // excitation zero where it absorbs
    let exc = dir.path().join("exc.csv");
    std::fs::write(&exc, "wavelength_nm,relative\n380,0\n480,0\n490,1\n780,1\n").unwrap();
    check(
        "excitation",
        &particles(
            &good_k,
            "diameter_um = 15.0",
            &format!(
                "{{ emission = \"{em}\", quantum_yield = 0.95, excitation = \"{}\" }}",
                exc.display()
            ),
        ),
        "",
        &[
            "cap.components[0].fluorescence.excitation",
            "zero",
            "extend the excitation spectrum",
        ],
    );
    // a quantum efficiency above 1
    check(
        "qy",
        &particles(
            &good_k,
            "diameter_um = 15.0",
            &format!("{{ emission = \"{em}\", quantum_yield = 1.2 }}"),
        ),
        "",
        &[
            "cap.components[0].fluorescence.quantum_yield",
            "exceeds 1",
            "[0, 1]",
        ],
    );
    // below absolute zero
    check(
        "cold",
        &particles(&good_k, "diameter_um = 15.0", &good_fl),
        "[operating]\ntemperature_c = -300.0\n",
        &[
            "operating.temperature_c",
            "absolute zero",
            "above −273.15 °C",
        ],
    );
    // D-values out of order
    check(
        "dvalues",
        &particles(
            &good_k,
            "size = { d_values = { d10_um = 20.0, d50_um = 15.0, d90_um = 25.0 } }",
            &good_fl,
        ),
        "",
        &["cap.components[0].size.d_values", "D10 < D50 < D90"],
    );
    // bad quenching
    check(
        "quench",
        &particles(
            &good_k,
            "diameter_um = 15.0",
            &format!("{{ emission = \"{em}\", quantum_yield = 0.9, quenching = {{ activation_ev = 0, rate = 1 }} }}"),
        ),
        "",
        &["cap.components[0].fluorescence.quenching", "activation_ev"],
    );
}

/// Every shipped dataset says it is literature-shaped and is a relative
/// two-column CSV; every shipped scene traces, with photon books that
/// balance and every photon of the source accounted for.
#[test]
fn the_phosphor_scenes_run_and_their_data_say_where_they_come_from() {
    let p = phosphors_dir();
    let mut files: Vec<PathBuf> = std::fs::read_dir(&p)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    let csvs: Vec<&PathBuf> = files
        .iter()
        .filter(|f| f.extension().is_some_and(|e| e == "csv"))
        .collect();
    let scenes: Vec<&PathBuf> = files
        .iter()
        .filter(|f| f.extension().is_some_and(|e| e == "toml"))
        .collect();
    assert!(csvs.len() >= 5 && scenes.len() >= 3, "{files:?}");
    for f in csvs {
        let text = std::fs::read_to_string(f).unwrap();
        assert!(
            text.contains("LITERATURE-SHAPED, NOT A VENDOR'S MEASUREMENT"),
            "{}",
            f.display()
        );
        assert!(text.contains("wavelength_nm,relative"), "{}", f.display());
    }
    let dir = tempfile::tempdir().unwrap();
    for s in scenes {
        let out = dir.path().join(s.file_stem().unwrap());
        ok(stokes([
            "run",
            s.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--photons",
            "1000",
        ]));
        let m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap())
                .unwrap();
        let buckets = m["buckets"].as_object().unwrap();
        let sum: f64 = buckets
            .iter()
            .filter(|(k, _)| !k.ends_with("_stderr") && k.as_str() != "sum")
            .map(|(_, v)| v.as_f64().unwrap())
            .sum();
        assert!(
            (sum - 1.0).abs() < 1e-12,
            "{}: buckets sum to {sum}",
            s.display()
        );
        // (rounded up to whole batches)
        let photons = m["photons"].as_u64().unwrap();
        assert!(
            (1000..1100).contains(&photons),
            "{}: {photons} photons",
            s.display()
        );
    }
}
