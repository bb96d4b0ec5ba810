//! End-to-end bad-input review of the scene-reading stages (docs/reference.md): the reference scene `data/scenes/white-led.toml` and its
//! EEM are copied into a temp dir and broken one way at a time; every stage
//! that reads a scene (`spectra`, `mesh`, `trace`, and `run` / `optimize`
//! where cheap) must exit 2 with a message naming the scene file and the
//! offending key (or line), print no panic, and leave no output or temp file
//! behind (an existing output stays untouched).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

const SCENE: &str = "white-led.toml";
const EEM: &str = "white-led-eem.csv";

/// A temp dir holding copies of the reference scene and its EEM.
fn scene_dir() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for f in [SCENE, EEM] {
        std::fs::copy(root().join("data/scenes").join(f), dir.path().join(f)).unwrap();
    }
    dir
}

/// Replaces `from` (which must occur in the scene) by `to`.
fn edit(dir: &Path, from: &str, to: &str) {
    let p = dir.join(SCENE);
    let s = std::fs::read_to_string(&p).unwrap();
    assert!(
        s.contains(from),
        "the reference scene no longer contains {from:?}"
    );
    std::fs::write(&p, s.replacen(from, to, 1)).unwrap();
}

/// A copy of the reference scene with `from` replaced by `to`.
fn broken(from: &str, to: &str) -> tempfile::TempDir {
    let dir = scene_dir();
    edit(dir.path(), from, to);
    dir
}

/// "line N" of the first line of the scene in `dir` that contains `text`.
fn line_of(dir: &Path, text: &str) -> String {
    let s = std::fs::read_to_string(dir.join(SCENE)).unwrap();
    let n = s
        .lines()
        .position(|l| l.contains(text))
        .expect("text in the scene")
        + 1;
    format!("line {n}")
}

/// Every file name under `dir`, recursively (hidden temp files included).
fn listing(dir: &Path) -> BTreeSet<PathBuf> {
    let mut out = BTreeSet::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                todo.push(p.clone());
            }
            out.insert(p.strip_prefix(dir).unwrap().to_path_buf());
        }
    }
    out
}

/// Runs `stokes args…` in `dir`; returns (exit code, stderr).
fn stokes(dir: &Path, args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_stokes"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("run stokes");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `stokes args…` in `dir` must exit 2, name every one of `words` on stderr,
/// not panic, and leave `dir` exactly as it was.
fn refused(dir: &Path, args: &[&str], words: &[&str]) {
    let before = listing(dir);
    let (code, err) = stokes(dir, args);
    assert_eq!(
        code,
        Some(2),
        "`stokes {}` should exit 2; stderr:\n{err}",
        args.join(" ")
    );
    assert!(
        !err.contains("panicked"),
        "`stokes {}` panicked:\n{err}",
        args.join(" ")
    );
    assert!(
        err.starts_with("error: "),
        "`stokes {}`: no error message:\n{err}",
        args.join(" ")
    );
    for w in words {
        assert!(
            err.contains(w),
            "`stokes {}`: stderr does not name {w:?}:\n{err}",
            args.join(" ")
        );
    }
    let after = listing(dir);
    assert_eq!(
        before,
        after,
        "`stokes {}` left files behind",
        args.join(" ")
    );
}

/// The scene-reading stages with the scene `scene` and `extra` flags.
fn stages<'a>(scene: &'a str, extra: &[&'a str]) -> Vec<Vec<&'a str>> {
    let mut v = vec![
        vec!["spectra", scene, "-o", "out.spectra"],
        vec!["mesh", scene, "-o", "out.ply"],
        vec![
            "trace",
            scene,
            "-o",
            "out.tally",
            "--geometry",
            "analytic",
            "--photons",
            "100",
        ],
    ];
    for a in &mut v {
        a.extend_from_slice(extra);
    }
    v
}

/// Every scene-reading stage refuses the scene in `dir` (with `extra` flags),
/// naming the scene file and `words`.
fn all_stages_refuse(dir: &Path, extra: &[&str], words: &[&str]) {
    let mut w = vec![SCENE];
    w.extend_from_slice(words);
    for args in stages(SCENE, extra) {
        refused(dir, &args, &w);
    }
}

/// `stokes run` refuses too, and creates no output directory.
fn run_refuses(dir: &Path, extra: &[&str], words: &[&str]) {
    let mut args = vec!["run", SCENE, "-o", "rundir", "--photons", "100", "-q"];
    args.extend_from_slice(extra);
    let mut w = vec![SCENE];
    w.extend_from_slice(words);
    refused(dir, &args, &w);
    assert!(!dir.join("rundir").exists());
}

#[test]
fn the_unbroken_copies_are_accepted() {
    // The control: the breaks below are what is refused, not the copy.
    let dir = scene_dir();
    let d = dir.path();
    let (code, err) = stokes(d, &["spectra", SCENE, "-o", "ok.spectra"]);
    assert_eq!(code, Some(0), "{err}");
    let (code, err) = stokes(d, &["mesh", SCENE, "-o", "ok.ply"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(d.join("ok.spectra").is_file() && d.join("ok.ply").is_file());
    let names: BTreeSet<PathBuf> = [SCENE, EEM, "ok.spectra", "ok.ply"]
        .iter()
        .map(PathBuf::from)
        .collect();
    assert_eq!(
        listing(d),
        names,
        "temp files left behind by a successful run"
    );
}

#[test]
fn unknown_keys_are_named_with_their_line() {
    let cases: [(&str, &str, &[&str]); 5] = [
        (
            "name = \"white-led\"\n",
            "name = \"white-led\"\nfoo = 1\n",
            &["unknown field `foo`", "line "],
        ),
        (
            "gap_mm = 0.005\n",
            "gap_mm = 0.005\ncolour = 1\n",
            &["unknown field `colour`", "line "],
        ),
        (
            "diameter_um = 15.0\n",
            "diameter_um = 15.0\nshine = 1\n",
            &["unknown field `shine`", "line "],
        ),
        (
            "peak_nm = 450, fwhm_nm = 20 }",
            "peak_nm = 450, fwhm_nm = 20, width = 3 }",
            &["unknown field `width`", "peak_nm", "line "],
        ),
        (
            "fluorescence = { eem = \"white-led-eem.csv\" }",
            "fluorescence = { eem = \"white-led-eem.csv\", qy = 1 }",
            &["fluorescence", "unknown field `qy`", "line "],
        ),
    ];
    for (from, to, words) in cases {
        let dir = broken(from, to);
        all_stages_refuse(dir.path(), &[], words);
    }
    // The line shown is the offending key's own line.
    let dir = broken("name = \"white-led\"\n", "name = \"white-led\"\nfoo = 1\n");
    all_stages_refuse(
        dir.path(),
        &[],
        &[&line_of(dir.path(), "foo = 1"), "foo = 1"],
    );
}

#[test]
fn other_malformed_tables_are_named() {
    let cases: [(&str, &str, &[&str]); 5] = [
        (
            "kind = \"particles\"",
            "kind = \"glitter\"",
            &["glitter", "particles", "bulk"],
        ),
        (
            "shape = \"cylinder\"",
            "shape = \"sphere\"",
            &["sphere", "cylinder"],
        ),
        ("power_w = 1.0\n", "\n", &["missing field `power_w`"]),
        (
            "fluorescence = { eem = \"white-led-eem.csv\" }",
            "fluorescence = { yield = 1 }",
            &["fluorescence", "eem", "emission"],
        ),
        ("pixels = 128", "pixels = -1", &["pixels", "-1"]),
    ];
    for (from, to, words) in cases {
        let dir = broken(from, to);
        all_stages_refuse(dir.path(), &[], words);
    }
}

#[test]
fn wrong_types_are_named_with_their_line() {
    let dir = broken("height_mm = 0.25", "height_mm = \"tall\"");
    all_stages_refuse(
        dir.path(),
        &[],
        &[
            "height_mm = \"tall\"",
            &line_of(dir.path(), "height_mm = \"tall\""),
            "expected f64",
        ],
    );
    let dir = broken("photons = 1_000_000", "photons = 1.5e6");
    all_stages_refuse(dir.path(), &[], &["photons", "line "]);
}

#[test]
fn nan_and_infinity_are_refused_by_key() {
    let cases: [(&str, &str, &[&str]); 6] = [
        (
            "height_mm = 0.25",
            "height_mm = nan",
            &["cap.height_mm", "positive finite length", "got NaN"],
        ),
        (
            "radius_mm = 1.25",
            "radius_mm = inf",
            &["cap.radius_mm", "positive finite length", "got inf"],
        ),
        ("power_w = 1.0", "power_w = nan", &["source.power_w = NaN"]),
        ("index = 1.5", "index = nan", &["cap.index", "finite"]),
        (
            "peak_nm = 450,",
            "peak_nm = nan,",
            &["source.spectrum", "peak_nm = NaN"],
        ),
        (
            "volume_fraction = 0.12",
            "volume_fraction = -inf",
            &["cap.components[0].volume_fraction = -inf"],
        ),
    ];
    for (from, to, words) in cases {
        let dir = broken(from, to);
        all_stages_refuse(dir.path(), &[], words);
    }
}

#[test]
fn negative_and_zero_sizes_are_refused_by_key() {
    let cases: [(&str, &str, &[&str]); 8] = [
        (
            "power_w = 1.0",
            "power_w = -1.0",
            &["source.power_w = -1", "positive power"],
        ),
        (
            "height_mm = 0.25",
            "height_mm = -0.25",
            &["cap.height_mm must be a positive finite length in mm, got -0.25"],
        ),
        (
            "radius_mm = 1.25",
            "radius_mm = -1.25",
            &["cap.radius_mm", "positive finite length", "got -1.25"],
        ),
        (
            "gap_mm = 0.005",
            "gap_mm = -0.005",
            &["cap.gap_mm", "≥ 0", "got -0.005"],
        ),
        ("pixels = 128", "pixels = 0", &["tally.pixels = 0", "≥ 1"]),
        (
            "pixels = 128",
            "pixels = 1000000",
            &["tally.pixels = 1000000", "at most"],
        ),
        (
            "diameter_um = 15.0",
            "diameter_um = 0.0",
            &["cap.components[0].diameter_um", "positive", "got 0"],
        ),
        (
            "reflectance = 0.6",
            "reflectance = 1.6",
            &["die.reflectance", "exceeds 1"],
        ),
    ];
    for (from, to, words) in cases {
        let dir = broken(from, to);
        all_stages_refuse(dir.path(), &[], words);
    }
}

#[test]
fn missing_data_files_are_named_by_key_and_path() {
    let dir = broken("eem = \"white-led-eem.csv\"", "eem = \"missing-eem.csv\"");
    all_stages_refuse(
        dir.path(),
        &[],
        &[
            "cap.components[0].fluorescence.eem",
            "missing-eem.csv",
            "no such file",
        ],
    );
    run_refuses(dir.path(), &[], &["missing-eem.csv"]);

    let dir = broken(
        "spectrum = { gaussian = { peak_nm = 450, fwhm_nm = 20 } }",
        "spectrum = \"led-missing.csv\"",
    );
    all_stages_refuse(dir.path(), &[], &["source.spectrum", "led-missing.csv"]);

    // A spectrum CSV that exists but is bad names its own line.
    let dir = broken("index = 1.5", "index = \"n.csv\"");
    std::fs::write(
        dir.path().join("n.csv"),
        "wavelength_nm,value\n380,1.5\n580,nan\n780,1.5\n",
    )
    .unwrap();
    all_stages_refuse(dir.path(), &[], &["cap.index", "n.csv", "3"]);
}

#[test]
fn a_bad_grid_is_refused() {
    for to in ["max_nm = 380", "max_nm = 300"] {
        let dir = broken("max_nm = 780", to);
        all_stages_refuse(dir.path(), &[], &["[grid]", "min_nm", "max_nm"]);
    }
    let dir = broken("step_nm = 5", "step_nm = 0");
    all_stages_refuse(dir.path(), &[], &["[grid]", "step_nm"]);
}

#[test]
fn volume_fractions_outside_0_1_are_refused() {
    for (to, shown) in [("1.0", "= 1 "), ("1.5", "= 1.5"), ("-0.1", "= -0.1")] {
        let dir = broken("volume_fraction = 0.12", &format!("volume_fraction = {to}"));
        all_stages_refuse(
            dir.path(),
            &[],
            &[
                &format!("cap.components[0].volume_fraction {shown}"),
                "[0, 1)",
            ],
        );
    }
    let dir = scene_dir();
    for c in ["1.0", "-0.1", "nan"] {
        all_stages_refuse(
            dir.path(),
            &["--concentration", c],
            &["--concentration", "[0, 1)"],
        );
    }
}

#[test]
fn bad_set_overrides_are_refused() {
    let dir = scene_dir();
    let d = dir.path();
    let cases: [(&str, &[&str]); 7] = [
        (
            "cap.nonexistent=1",
            &["unknown field `nonexistent`", "--set"],
        ),
        ("nosuch.table.key=1", &["unknown field `nosuch`"]),
        ("cap.height_mm", &["--set cap.height_mm", "KEY=VALUE"]),
        ("cap..height_mm=1", &["--set", "dotted key"]),
        (
            "cap.components.5.volume_fraction=0.1",
            &["cap.components", "out of range"],
        ),
        ("cap.height_mm.x=1", &["cap.height_mm", "not a table"]),
        (
            "cap.height_mm=-0.3",
            &["cap.height_mm", "positive finite length", "got -0.3"],
        ),
    ];
    for (set, words) in cases {
        all_stages_refuse(d, &["--set", set], words);
    }
    run_refuses(d, &["--set", "cap.height_mm=-0.3"], &["cap.height_mm"]);
    run_refuses(d, &["--set", "cap.nonexistent=1"], &["nonexistent"]);
}

#[test]
fn concentration_needs_a_particle_component() {
    // No components at all.
    let dir = scene_dir();
    let p = dir.path().join(SCENE);
    let s = std::fs::read_to_string(&p).unwrap();
    let cut = s.find("[[cap.components]]").unwrap();
    let end = s.find("[tally]").unwrap();
    let no_components = format!("{}{}", &s[..cut], &s[end..]);
    std::fs::write(&p, &no_components).unwrap();
    all_stages_refuse(
        dir.path(),
        &["--concentration", "0.1"],
        &["--concentration", "cap.components"],
    );
    run_refuses(
        dir.path(),
        &["--concentration", "0.1"],
        &["--concentration"],
    );

    // Only a bulk component.
    let bulk = no_components.replacen(
        "[tally]",
        "[[cap.components]]\nkind = \"bulk\"\nscattering_per_mm = 10.0\n\n[tally]",
        1,
    );
    std::fs::write(&p, bulk).unwrap();
    all_stages_refuse(
        dir.path(),
        &["--concentration", "0.1"],
        &["--concentration", "kind = \"particles\""],
    );
    // optimize over the concentration refuses before making its directory.
    refused(
        dir.path(),
        &[
            "optimize",
            SCENE,
            "--param",
            "concentration",
            "--range",
            "0.02..0.2",
            "-o",
            "opt",
            "--photons",
            "100",
        ],
        &[SCENE, "--concentration", "particles"],
    );
}

#[test]
fn a_missing_or_foreign_scene_file_is_refused() {
    let dir = scene_dir();
    let d = dir.path();
    for args in stages("nothere.toml", &[]) {
        refused(d, &args, &["nothere.toml", "cannot read"]);
    }
    // The EEM CSV is not TOML: the message names the file and the line.
    for args in stages(EEM, &[]) {
        refused(d, &args, &[EEM, "not a valid TOML scene", "line "]);
    }
    std::fs::write(d.join("junk.toml"), "this is not toml\n[[[\n").unwrap();
    for args in stages("junk.toml", &[]) {
        refused(d, &args, &["junk.toml", "line 1"]);
    }
    std::fs::write(d.join("bin.toml"), [0u8, 159, 146, 150, 255, 0]).unwrap();
    for args in stages("bin.toml", &[]) {
        refused(d, &args, &["bin.toml", "UTF-8"]);
    }
    // A directory is not a scene either.
    std::fs::create_dir(d.join("dir.toml")).unwrap();
    for args in stages("dir.toml", &[]) {
        refused(d, &args, &["dir.toml"]);
    }
}

#[test]
fn all_problems_are_listed_at_once() {
    let dir = broken("height_mm = 0.25", "height_mm = -0.25");
    edit(
        dir.path(),
        "volume_fraction = 0.12",
        "volume_fraction = 1.2",
    );
    edit(
        dir.path(),
        "eem = \"white-led-eem.csv\"",
        "eem = \"gone.csv\"",
    );
    all_stages_refuse(
        dir.path(),
        &[],
        &[
            "3 problems",
            "cap.height_mm must be a positive finite length in mm, got -0.25",
            "volume_fraction = 1.2",
            "gone.csv",
        ],
    );
}

#[test]
fn a_refused_run_leaves_an_existing_output_untouched() {
    let dir = scene_dir();
    let d = dir.path();
    assert_eq!(
        stokes(d, &["spectra", SCENE, "-o", "out.spectra"]).0,
        Some(0)
    );
    assert_eq!(stokes(d, &["mesh", SCENE, "-o", "out.ply"]).0, Some(0));
    let spectra = std::fs::read(d.join("out.spectra")).unwrap();
    let ply = std::fs::read(d.join("out.ply")).unwrap();
    edit(d, "height_mm = 0.25", "height_mm = -0.25");
    refused(
        d,
        &["spectra", SCENE, "-o", "out.spectra"],
        &["cap.height_mm"],
    );
    refused(d, &["mesh", SCENE, "-o", "out.ply"], &["cap.height_mm"]);
    assert_eq!(std::fs::read(d.join("out.spectra")).unwrap(), spectra);
    assert_eq!(std::fs::read(d.join("out.ply")).unwrap(), ply);
}

#[test]
fn a_non_closed_user_mesh_is_refused() {
    let dir = broken(
        "shape = \"cylinder\"",
        "shape = \"mesh\"\nfile = \"open.ply\"",
    );
    let d = dir.path();
    refused(
        d,
        &["mesh", SCENE, "-o", "out.ply"],
        &["cap.file", "no such file", "open.ply"],
    );
    // One triangle: an open surface.
    let open = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
                element face 1\nproperty list uchar int vertex_indices\nend_header\n\
                0 0 0.1\n1 0 0.1\n0 1 0.1\n3 0 1 2\n";
    std::fs::write(d.join("open.ply"), open).unwrap();
    refused(
        d,
        &["mesh", SCENE, "-o", "out.ply"],
        &[SCENE, "open.ply", "not closed"],
    );
    std::fs::write(d.join("open.ply"), "solid cap\nendsolid\n").unwrap();
    refused(
        d,
        &["mesh", SCENE, "-o", "out.ply"],
        &[SCENE, "open.ply", "not a PLY file"],
    );
}
