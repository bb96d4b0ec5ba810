//! No command overwrites what it did not make, one writer per tally, and
//! safe file writing, end to end with the `stokes` binary on the tiny scene.

use std::path::Path;
use std::process::Command;

mod common;
use common::{ok, refused, stokes_in as stokes, tiny_dir_with_spectra as tiny_dir, TINY};

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

const USER_PLY: &[u8] =
    b"ply\nformat ascii 1.0\ncomment made in blender\nelement vertex 0\nend_header\n";

#[test]
fn no_stage_overwrites_an_input_or_a_file_of_another_format() {
    let dir = tiny_dir();
    let d = dir.path();
    std::fs::write(d.join("notes.csv"), b"wavelength,value\n450,1\n").unwrap();
    std::fs::write(d.join("base.ply"), USER_PLY).unwrap();
    let before = names(d);
    for (args, needles) in [
        (
            &["spectra", "tiny.toml", "-o", "tiny.toml"][..],
            &["tiny.toml", "input"][..],
        ),
        (
            &["spectra", "tiny.toml", "-o", "./notes.csv"],
            &["notes.csv", "not a stokes .spectra"],
        ),
        (
            &["mesh", "tiny.toml", "-o", "base.ply"],
            &["base.ply", "not a stokes PLY"],
        ),
        (
            &["mesh", "tiny.toml", "-o", "tiny.spectra"],
            &["tiny.spectra"],
        ),
        (
            &[
                "trace",
                "tiny.toml",
                "--geometry",
                "analytic",
                "--spectra",
                "tiny.spectra",
                "-o",
                "tiny.spectra",
            ],
            &["input"],
        ),
        (
            &[
                "trace",
                "tiny.toml",
                "--geometry",
                "analytic",
                "--spectra",
                "tiny.spectra",
                "-o",
                "notes.csv",
            ],
            &["not a stokes tally"],
        ),
    ] {
        let o = stokes(args, d);
        refused(&o, needles);
    }
    assert_eq!(names(d), before, "a refused command left a file");
    assert_eq!(std::fs::read_to_string(d.join("tiny.toml")).unwrap(), TINY);
    assert_eq!(std::fs::read(d.join("base.ply")).unwrap(), USER_PLY);
    // A stage's own output is replaced as before.
    ok(stokes(&["spectra", "tiny.toml", "-o", "tiny.spectra"], d));
    ok(stokes(&["mesh", "tiny.toml", "-o", "tiny.ply"], d));
    ok(stokes(&["mesh", "tiny.toml", "-o", "tiny.ply"], d));
}

#[test]
fn run_into_a_directory_with_the_users_own_scene_ply_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("user.toml"), TINY).unwrap();
    std::fs::write(d.join("scene.ply"), USER_PLY).unwrap();
    let o = stokes(
        &["run", "user.toml", "-o", ".", "--photons", "2000", "-q"],
        d,
    );
    refused(&o, &["scene.ply", "not a stokes PLY"]);
    assert_eq!(names(d), ["scene.ply", "user.toml"]);
    assert_eq!(std::fs::read(d.join("scene.ply")).unwrap(), USER_PLY);
}

#[test]
fn a_missing_output_directory_is_an_error_and_nothing_is_created() {
    let dir = tiny_dir();
    let d = dir.path();
    let before = names(d);
    let trace = [
        "trace",
        "tiny.toml",
        "--geometry",
        "analytic",
        "--spectra",
        "tiny.spectra",
        "-o",
        "no/such/x.tally",
    ];
    refused(
        &stokes(&trace, d),
        &["no/such", "does not exist", "mkdir -p"],
    );
    refused(
        &stokes(&["spectra", "tiny.toml", "-o", "no/such/x.spectra"], d),
        &["does not exist"],
    );
    refused(
        &stokes(
            &["run", "tiny.toml", "-o", "no/such", "--photons", "2000"],
            d,
        ),
        &["no", "does not exist"],
    );
    ok(stokes(
        &["analyze", "--write-synthetic-tally", "syn.tally"],
        d,
    ));
    refused(
        &stokes(&["analyze", "syn.tally", "-o", "no/such"], d),
        &["does not exist"],
    );
    let mut after = before.clone();
    after.push("syn.tally".into());
    after.sort();
    assert_eq!(names(d), after);
}

#[test]
fn analyze_writes_its_set_all_or_nothing_and_over_its_own_files_only() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(stokes(
        &["analyze", "--write-synthetic-tally", "syn.tally"],
        d,
    ));
    std::fs::create_dir(d.join("out")).unwrap();
    std::fs::write(d.join("out/image.png"), b"my holiday photo").unwrap();
    refused(
        &stokes(&["analyze", "syn.tally", "-o", "out", "-q"], d),
        &["image.png", "not a PNG"],
    );
    assert_eq!(
        names(&d.join("out")),
        ["image.png"],
        "a refused analyze wrote part of its set"
    );
    std::fs::remove_file(d.join("out/image.png")).unwrap();
    ok(stokes(&["analyze", "syn.tally", "-o", "out", "-q"], d));
    ok(stokes(&["analyze", "syn.tally", "-o", "out", "-q"], d));
    assert_eq!(
        names(&d.join("out")),
        [
            "angular.csv",
            "image.exr",
            "image.png",
            "metrics.json",
            "spectra.csv"
        ]
    );
    // The tally itself is an input: analyze into its own name is refused.
    refused(
        &stokes(
            &["analyze", "--write-synthetic-tally", "out/metrics.json"],
            d,
        ),
        &["not a stokes tally"],
    );
}

#[test]
fn the_longest_file_name_traces_with_its_sidecar() {
    let dir = tiny_dir();
    let d = dir.path();
    let name = format!("{}.tally", "t".repeat(249));
    ok(stokes(
        &[
            "trace",
            "tiny.toml",
            "--geometry",
            "analytic",
            "--spectra",
            "tiny.spectra",
            "-o",
            &name,
            "--photons",
            "3200",
        ],
        d,
    ));
    let t = tally::read_tally_file(&d.join(&name)).unwrap();
    assert_eq!(t.photons(), 3200);
    assert!(
        tally::read_run_sidecar(&d.join(&name)).unwrap().is_some(),
        "no sidecar: {:?}",
        names(d)
    );
    assert!(
        !names(d)
            .iter()
            .any(|n| n.ends_with(".tmp") || n.ends_with(".lock")),
        "{:?}",
        names(d)
    );
}

#[test]
fn two_traces_on_one_tally_the_second_exits_2_naming_the_first() {
    let dir = tiny_dir();
    let d = dir.path();
    let mut first = Command::new(env!("CARGO_BIN_EXE_stokes"))
        .args([
            "trace",
            "tiny.toml",
            "--geometry",
            "analytic",
            "--spectra",
            "tiny.spectra",
            "-o",
            "x.tally",
        ])
        .args([
            "--photons",
            "400000000",
            "--batch-photons",
            "500",
            "--threads",
            "1",
            "--checkpoint-s",
            "0.2",
        ])
        .current_dir(d)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while !d.join("x.tally").exists() {
        assert!(t0.elapsed().as_secs() < 30, "no checkpoint after 30 s");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let holder = std::fs::read_to_string(d.join("x.tally.lock")).unwrap();
    assert!(holder.contains(&format!("pid {}", first.id())), "{holder}");
    for extra in [&["--seed", "9"][..], &["--shard", "1/2"][..]] {
        let mut args = vec![
            "trace",
            "tiny.toml",
            "--geometry",
            "analytic",
            "--spectra",
            "tiny.spectra",
            "-o",
            "x.tally",
        ];
        args.extend_from_slice(&["--photons", "4000"]);
        args.extend_from_slice(extra);
        refused(
            &stokes(&args, d),
            &["x.tally", &format!("pid {}", first.id()), "being written"],
        );
    }
    // A merge into it is refused too.
    refused(
        &stokes(&["merge", "x.tally", "-o", "x.tally"], d),
        &["input"],
    );
    let k = Command::new("kill")
        .args(["-INT", &first.id().to_string()])
        .status()
        .unwrap();
    assert!(k.success());
    assert_eq!(first.wait().unwrap().code(), Some(130));
    assert!(
        !d.join("x.tally.lock").exists(),
        "the lock outlived the trace"
    );
    let t = tally::read_tally_file(&d.join("x.tally")).unwrap();
    assert_eq!(t.header.seed, 3, "the second run changed the tally");
}

#[test]
fn analyze_guards_and_replaces_its_far_field_files_and_drops_stale_ones() {
    let dir = tiny_dir();
    let d = dir.path();
    let trace = |out: &str, farfield: bool| {
        let mut args = vec![
            "trace",
            "tiny.toml",
            "--spectra",
            "tiny.spectra",
            "--geometry",
            "analytic",
            "-o",
            out,
            "--photons",
            "2000",
        ];
        if farfield {
            args.extend_from_slice(&[
                "--set",
                "farfield.theta_step_deg=10",
                "--set",
                "farfield.phi_bins=4",
            ]);
        }
        ok(stokes(&args, d));
    };
    trace("ff.tally", true);
    trace("plain.tally", false);
    let far = [
        "color_over_angle.csv",
        "farfield.csv",
        "farfield.ies",
        "farfield.ldt",
    ];
    // A user's own photometry under each far-field name is never replaced,
    // and a refused analyze writes nothing of its set.
    let users: [(&str, &[u8]); 4] = [
        (
            "farfield.ies",
            b"IESNA:LM-63-2002\n[TEST] lab measurement\n",
        ),
        ("farfield.ldt", b"ACME Lighting\r\n1\r\n1\r\n"),
        ("farfield.csv", b"angle,cd\n0,100\n"),
        ("color_over_angle.csv", b"theta,duv\n"),
    ];
    for (name, bytes) in users {
        let out = d.join(format!("out_{name}"));
        std::fs::create_dir(&out).unwrap();
        std::fs::write(out.join(name), bytes).unwrap();
        let o = format!("out_{name}");
        refused(
            &stokes(&["analyze", "ff.tally", "-o", &o, "-q"], d),
            &[name, "stokes replaces only its own outputs"],
        );
        assert_eq!(
            names(&out),
            [name],
            "a refused analyze wrote part of its set"
        );
        assert_eq!(std::fs::read(out.join(name)).unwrap(), bytes);
    }
    std::fs::create_dir(d.join("out")).unwrap();
    ok(stokes(&["analyze", "ff.tally", "-o", "out", "-q"], d));
    let first = std::fs::read(d.join("out/farfield.ies")).unwrap();
    // Its own far-field files are replaced by a second analyze.
    ok(stokes(&["analyze", "ff.tally", "-o", "out", "-q"], d));
    assert_eq!(std::fs::read(d.join("out/farfield.ies")).unwrap(), first);
    let mut all: Vec<&str> = vec![
        "angular.csv",
        "image.exr",
        "image.png",
        "metrics.json",
        "spectra.csv",
    ];
    all.extend(far);
    all.sort();
    assert_eq!(names(&d.join("out")), all);
    // A tally without a far-field into the same directory: the far-field
    // files of the earlier analysis do not stay beside its metrics.
    ok(stokes(&["analyze", "plain.tally", "-o", "out", "-q"], d));
    let left = names(&d.join("out"));
    for f in far {
        assert!(!left.iter().any(|n| n == f), "stale {f} left: {left:?}");
    }
}
