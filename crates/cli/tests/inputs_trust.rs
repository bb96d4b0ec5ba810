//! Trust in the inputs (issue 10, items 1, 5, 6, 7, 8), end to end with the
//! built binary in temp dirs:
//! - a `.spectra` or `.ply` made for another scene (an override, another
//!   scene file, a die moved inside the `.ply`) is refused with exit 2, the
//!   key that differs and the command that fixes it, and no tally written;
//! - devices, FIFOs and oversized files as inputs are refused, not read;
//! - errors quote at most a short, escaped excerpt of what they read;
//! - physics that cannot exist (packing above 0.64, a central zone larger
//!   than the cap's top, a source larger than its die) is refused;
//! - no photon is trapped on the 5 µm gap under a large matched box.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

const SCENE: &str = "white-led.toml";

/// A temp dir with the reference scene, its EEM, and `k.spectra` / `k.ply`
/// made from it.
fn made_dir() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for f in [SCENE, "white-led-eem.csv", "white-led-kasha.toml"] {
        std::fs::copy(root().join("data/scenes").join(f), dir.path().join(f)).unwrap();
    }
    ok(dir.path(), &["spectra", SCENE, "-o", "k.spectra"]);
    ok(dir.path(), &["mesh", SCENE, "-o", "k.ply"]);
    dir
}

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

fn ok(dir: &Path, args: &[&str]) -> String {
    let (code, err) = stokes(dir, args);
    assert_eq!(code, Some(0), "`stokes {}` failed:\n{err}", args.join(" "));
    err
}

/// Exit 2, every one of `words` on stderr, no panic, no new file in `dir`.
fn refused(dir: &Path, args: &[&str], words: &[&str]) -> String {
    let before: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    let (code, err) = stokes(dir, args);
    assert_eq!(
        code,
        Some(2),
        "`stokes {}` should exit 2:\n{err}",
        args.join(" ")
    );
    assert!(
        !err.contains("panicked"),
        "`stokes {}` panicked:\n{err}",
        args.join(" ")
    );
    for w in words {
        assert!(
            err.contains(w),
            "`stokes {}`: stderr does not name {w:?}:\n{err}",
            args.join(" ")
        );
    }
    let mut after: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    let mut b = before.clone();
    b.sort();
    after.sort();
    assert_eq!(b, after, "`stokes {}` left files behind", args.join(" "));
    err
}

fn trace_args<'a>(extra: &[&'a str]) -> Vec<&'a str> {
    let mut a = vec![
        "trace",
        SCENE,
        "--spectra",
        "k.spectra",
        "--mesh",
        "k.ply",
        "-o",
        "t.tally",
        "--photons",
        "64",
    ];
    a.extend_from_slice(extra);
    a
}

#[test]
fn inputs_made_for_another_scene_are_refused_by_key() {
    let dir = made_dir();
    let d = dir.path();
    // Optical keys: the .spectra is refused, naming the key and `stokes spectra`.
    for (set, key) in [
        (
            "cap.components.0.diameter_um=5",
            "cap.components.0.diameter_um",
        ),
        ("die.reflectance=0.3", "die.reflectance"),
        (
            "source.spectrum.gaussian.peak_nm=460",
            "source.spectrum.gaussian.peak_nm",
        ),
        ("cap.index=1.4", "cap.index"),
        (
            "cap.components.0.fluorescence.anti_stokes=true",
            "cap.components.0.fluorescence.anti_stokes",
        ),
    ] {
        refused(
            d,
            &trace_args(&["--set", set]),
            &["k.spectra", key, "stokes spectra"],
        );
    }
    // Geometry keys: the .ply is refused, naming the key and `stokes mesh`.
    for (set, key) in [
        ("cap.height_mm=0.3", "cap.height_mm"),
        ("cap.radius_mm=1", "cap.radius_mm"),
        ("cap.gap_mm=0.05", "cap.gap_mm"),
        ("die.size_mm=[0.8,0.8]", "die.size_mm"),
        ("cap.segments=64", "cap.segments"),
    ] {
        let mut extra = vec!["--set", set];
        if set.starts_with("die.") {
            extra.extend(["--set", "source.size_mm=[0.8,0.8]"]);
        }
        refused(d, &trace_args(&extra), &["k.ply", key, "stokes mesh"]);
    }
    // What trace applies itself is not refused: the volume fraction, the run.
    ok(
        d,
        &trace_args(&["--concentration", "0.05", "--set", "tally.pixels=8"]),
    );
    std::fs::remove_file(d.join("t.tally")).unwrap();
    let _ = std::fs::remove_file(d.join("t.tally.run.json"));
    // A .spectra of another scene file.
    ok(
        d,
        &["spectra", "white-led-kasha.toml", "-o", "kasha.spectra"],
    );
    refused(
        d,
        &[
            "trace",
            SCENE,
            "--spectra",
            "kasha.spectra",
            "--mesh",
            "k.ply",
            "-o",
            "t.tally",
        ],
        &[
            "kasha.spectra",
            "cap.components.0.fluorescence",
            "stokes spectra",
        ],
    );
}

#[test]
fn a_die_moved_or_a_cap_changed_inside_the_ply_is_refused() {
    let dir = made_dir();
    let d = dir.path();
    let bytes = std::fs::read(d.join("k.ply")).unwrap();
    let m = geometry::read_scene_meshes(&bytes, "k.ply").unwrap();
    let stamp = m
        .scene_geometry
        .clone()
        .expect("stokes mesh records the scene geometry");
    let write = |name: &str,
                 cap: &geometry::TaggedMesh,
                 die: Option<&geometry::TaggedMesh>,
                 stamp: Option<&str>| {
        let b = geometry::write_scene_meshes_stamped(
            cap,
            die,
            m.analytic_cap.as_ref(),
            stamp,
            geometry::PlyEncoding::BinaryLittleEndian,
            "test",
        );
        std::fs::write(d.join(name), b).unwrap();
    };
    // The die moved 0.3 mm in x, the record kept.
    let mut die = m.die.clone().unwrap();
    die.vertices.iter_mut().for_each(|v| v.x += 0.3);
    write("moved.ply", &m.cap, Some(&die), Some(&stamp));
    let args = [
        "trace",
        SCENE,
        "--spectra",
        "k.spectra",
        "--mesh",
        "moved.ply",
        "-o",
        "t.tally",
    ];
    refused(
        d,
        &args,
        &["moved.ply", "die mesh", "die.size_mm", "stokes mesh"],
    );
    // The cap mesh lowered onto the die (another gap), the record kept: traced
    // as triangles it would not be the scene's cap.
    let mut cap = m.cap.clone();
    cap.vertices
        .iter_mut()
        .for_each(|v| v.z = (v.z - 0.005).max(0.0) * 0.5);
    let b = geometry::write_scene_meshes_stamped(
        &cap,
        m.die.as_ref(),
        None,
        Some(&stamp),
        geometry::PlyEncoding::BinaryLittleEndian,
        "test",
    );
    std::fs::write(d.join("lowered.ply"), b).unwrap();
    let args = [
        "trace",
        SCENE,
        "--spectra",
        "k.spectra",
        "--mesh",
        "lowered.ply",
        "--geometry",
        "mesh",
        "-o",
        "t.tally",
    ];
    refused(d, &args, &["lowered.ply", "cap mesh", "stokes mesh"]);
    // No record at all (an older stokes, another program).
    write("old.ply", &m.cap, m.die.as_ref(), None);
    let args = [
        "trace",
        SCENE,
        "--spectra",
        "k.spectra",
        "--mesh",
        "old.ply",
        "-o",
        "t.tally",
    ];
    refused(d, &args, &["old.ply", "scene_geometry", "stokes mesh"]);
    // The untouched file still traces.
    ok(d, &trace_args(&[]));
}

#[test]
fn non_regular_and_oversized_input_files_are_refused() {
    let dir = made_dir();
    let d = dir.path();
    let fifo = d.join("fifo");
    let st = Command::new("mkfifo").arg(&fifo).status().expect("mkfifo");
    assert!(st.success());
    // A 65 MiB sparse scene: above the text limit, refused before reading.
    let big = std::fs::File::create(d.join("big.toml")).unwrap();
    big.set_len(65 << 20).unwrap();
    drop(big);
    for (args, words) in [
        (
            vec!["spectra", "/dev/zero", "-o", "x.spectra"],
            vec!["/dev/zero", "not a regular file"],
        ),
        (
            vec!["spectra", "fifo", "-o", "x.spectra"],
            vec!["fifo", "not a regular file"],
        ),
        (
            vec!["spectra", "big.toml", "-o", "x.spectra"],
            vec!["big.toml", "limit"],
        ),
        (
            vec![
                "spectra",
                SCENE,
                "--set",
                "source.spectrum=/dev/urandom",
                "-o",
                "x.spectra",
            ],
            vec!["/dev/urandom", "source.spectrum"],
        ),
        (
            vec![
                "spectra",
                SCENE,
                "--set",
                "cap.components.0.fluorescence.eem=fifo",
                "-o",
                "x.spectra",
            ],
            vec!["fifo", "eem"],
        ),
        (
            vec![
                "trace",
                SCENE,
                "--spectra",
                "/dev/zero",
                "--mesh",
                "k.ply",
                "-o",
                "t.tally",
            ],
            vec!["/dev/zero", "not a regular file"],
        ),
        (
            vec![
                "trace",
                SCENE,
                "--spectra",
                "k.spectra",
                "--mesh",
                "fifo",
                "-o",
                "t.tally",
            ],
            vec!["fifo", "not a regular file"],
        ),
        (
            vec!["spectra", "--show", "fifo"],
            vec!["fifo", "not a regular file"],
        ),
    ] {
        refused(d, &args, &words);
    }
}

#[test]
fn errors_quote_only_a_short_escaped_excerpt() {
    let dir = made_dir();
    let d = dir.path();
    // A 5 MB line in a spectrum CSV, with an escape sequence in it.
    let mut csv = String::from("wavelength_nm,value\n\u{1b}[31m");
    csv.push_str(&"9".repeat(5 << 20));
    csv.push_str(",1\n");
    std::fs::write(d.join("long.csv"), csv).unwrap();
    let args = [
        "spectra",
        SCENE,
        "--set",
        "source.spectrum=\"long.csv\"",
        "-o",
        "x.spectra",
    ];
    let err = refused(d, &args, &["long.csv"]);
    assert!(err.len() < 2000, "{} bytes of error", err.len());
    assert!(
        !err.contains('\u{1b}'),
        "a raw escape character reached stderr:\n{err}"
    );
    // A secret-looking first line is not echoed.
    std::fs::write(d.join("secret.csv"), "root:x:0:0:root:/root:/bin/bash\n").unwrap();
    let args = [
        "spectra",
        SCENE,
        "--set",
        "source.spectrum=\"secret.csv\"",
        "-o",
        "x.spectra",
    ];
    let err = refused(d, &args, &["secret.csv", "header"]);
    assert!(!err.contains("root:x"), "{err}");
    // A file with NUL bytes (like /proc/self/environ) is not quoted at all.
    std::fs::write(d.join("environ.csv"), "HOME=/root\0SECRET=hunter2\0").unwrap();
    let args = [
        "spectra",
        SCENE,
        "--set",
        "source.spectrum=\"environ.csv\"",
        "-o",
        "x.spectra",
    ];
    let err = refused(d, &args, &["environ.csv", "NUL"]);
    assert!(!err.contains("hunter2") && !err.contains("HOME"), "{err}");
    // The scene name with an ANSI escape is refused, and escaped in the message.
    let err = refused(
        d,
        &[
            "spectra",
            SCENE,
            "--set",
            "name=\"\\u001b[2Jboom\"",
            "-o",
            "x.spectra",
        ],
        &["name"],
    );
    assert!(!err.contains('\u{1b}'), "{err}");
    // A foreign file given as the scene: its text is not echoed beyond an excerpt.
    let mut foreign = "secret-token-".repeat(1000);
    foreign.push_str(" = = =\n");
    std::fs::write(d.join("foreign.toml"), foreign).unwrap();
    let err = refused(
        d,
        &["spectra", "foreign.toml", "-o", "x.spectra"],
        &["foreign.toml", "line 1"],
    );
    assert!(
        err.len() < 1000 && err.matches("secret-token-").count() <= 4,
        "{err}"
    );
}

#[test]
fn physics_that_cannot_exist_is_refused() {
    let dir = made_dir();
    let d = dir.path();
    for (set, words) in [
        (
            "cap.components.0.volume_fraction=0.9",
            vec!["volume_fraction", "0.64"],
        ),
        (
            "tally.central_zone_mm=[3.0,3.0]",
            vec!["tally.central_zone_mm", "cap's top"],
        ),
        (
            "source.size_mm=[2.0,1.0]",
            vec!["source.size_mm", "die.size_mm"],
        ),
    ] {
        for args in [
            vec!["spectra", SCENE, "--set", set, "-o", "x.spectra"],
            vec!["mesh", SCENE, "--set", set, "-o", "x.ply"],
            trace_args(&["--set", set]),
        ] {
            refused(d, &args, &words);
        }
    }
    refused(
        d,
        &trace_args(&["--concentration", "0.7"]),
        &["volume_fraction", "0.64"],
    );
    let args = [
        "optimize",
        SCENE,
        "--param",
        "concentration",
        "--range",
        "0.7..0.99",
        "-o",
        "opt",
    ];
    refused(d, &args, &["--range", "0.64"]);
    // The edge itself is allowed.
    ok(
        d,
        &trace_args(&[
            "--concentration",
            "0.64",
            "--set",
            "tally.central_zone_mm=[2.5,2.5]",
        ]),
    );
}

/// A matched 100 mm box over a 5 µm gap (issue 10, item 8): before the fix 4
/// of 20 000 photons ended `truncated` after 10⁶ interface events each.
#[test]
fn no_photon_is_trapped_on_a_thin_gap_under_a_large_box() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene = r#"
name = "matched-box"
[grid]
min_nm = 440
max_nm = 460
step_nm = 20
[source]
shape = "point"
emission = "lambertian"
spectrum = 1.0
power_w = 1.0
[cap]
shape = "box"
size_mm = [100.0, 100.0, 100.0]
gap_mm = 0.005
index = 1.0
[[cap.components]]
kind = "bulk"
scattering_per_mm = 10.0
anisotropy = 0.8
absorption_per_mm = 0.01
"#;
    std::fs::write(d.join("box.toml"), scene).unwrap();
    ok(
        d,
        &[
            "run",
            "box.toml",
            "-o",
            "out",
            "--photons",
            "20000",
            "--threads",
            "1",
            "-q",
        ],
    );
    let t = tally::read_tally_file(&d.join("out/scene.tally")).unwrap();
    let truncated = t.totals.buckets[tally::Bucket::Truncated as usize];
    assert_eq!(t.totals.photons, 20000);
    assert_eq!(truncated, 0, "{truncated} photons trapped");
}
