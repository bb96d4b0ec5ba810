//! `stokes run` validates before its first stage, rebuilds a stage's output
//! only when it changed, never under a tally traced with the old one, and
//! returns only when everything is saved — also after Ctrl-C.

use std::process::Command;

mod common;
use common::{ok, stderr, stokes_in as stokes, TINY};

fn tiny_dir() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("tiny.toml"), TINY).unwrap();
    dir
}

#[test]
fn a_bad_flag_is_refused_before_any_stage_writes() {
    let dir = tiny_dir();
    let d = dir.path();
    for bad in [
        &["--mode", "fast"][..],
        &["--geometry", "sphere"],
        &["--photons", "0"],
        &["--batch-photons", "0"],
    ] {
        let mut args = vec!["run", "tiny.toml", "-o", "r"];
        args.extend_from_slice(bad);
        let o = stokes(&args, d);
        assert_eq!(o.status.code(), Some(2), "{bad:?}: {}", stderr(&o));
        assert!(
            stderr(&o).contains(bad[0]) || stderr(&o).contains(bad[1]),
            "{bad:?}: {}",
            stderr(&o)
        );
        assert!(!d.join("r").exists(), "{bad:?} created the run directory");
    }
}

#[test]
fn a_changed_scene_rebuilds_nothing_under_an_existing_tally_and_an_unchanged_one_resumes() {
    let dir = tiny_dir();
    let d = dir.path();
    ok(stokes(
        &["run", "tiny.toml", "-o", "r", "--photons", "3200", "-q"],
        d,
    ));
    let files = ["scene.spectra", "scene.ply", "scene.tally", "metrics.json"];
    let snapshot = || -> Vec<(Vec<u8>, std::time::SystemTime)> {
        files
            .iter()
            .map(|f| {
                let p = d.join("r").join(f);
                (
                    std::fs::read(&p).unwrap(),
                    std::fs::metadata(&p).unwrap().modified().unwrap(),
                )
            })
            .collect()
    };
    let before = snapshot();
    for change in ["cap.height_mm=0.3", "source.power_w=2.0"] {
        let o = stokes(
            &[
                "run",
                "tiny.toml",
                "-o",
                "r",
                "--photons",
                "3200",
                "-q",
                "--set",
                change,
            ],
            d,
        );
        assert_eq!(o.status.code(), Some(2), "{change}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("scene.tally"),
            "{change}: {}",
            stderr(&o)
        );
        assert!(
            snapshot() == before,
            "{change}: a refused run changed a file of the directory"
        );
    }
    // The same run again: the stage outputs are not rebuilt (same bytes, same
    // modification time) and the trace continues to more photons.
    ok(stokes(
        &["run", "tiny.toml", "-o", "r", "--photons", "6400", "-q"],
        d,
    ));
    let after = snapshot();
    assert!(
        after[0] == before[0] && after[1] == before[1],
        "an unchanged stage output was rewritten"
    );
    let t = tally::read_tally_file(&d.join("r/scene.tally")).unwrap();
    assert_eq!(t.photons(), 6400);
    let leftovers: Vec<_> = std::fs::read_dir(d.join("r"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn ctrl_c_returns_only_after_the_trace_has_saved_even_quiet() {
    let dir = tiny_dir();
    let d = dir.path();
    let child = Command::new(env!("CARGO_BIN_EXE_stokes"))
        .args([
            "run",
            "tiny.toml",
            "-o",
            "r",
            "--photons",
            "400000000",
            "--batch-photons",
            "500",
            "--threads",
            "1",
            "-q",
        ])
        .current_dir(d)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // The trace stage holds its lock while it runs.
    let lock = d.join("r/scene.tally.lock");
    let t0 = std::time::Instant::now();
    while !lock.exists() {
        assert!(t0.elapsed().as_secs() < 60, "the trace stage did not start");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    std::thread::sleep(std::time::Duration::from_millis(300));
    let k = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(k.success());
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("interrupted"),
        "no interrupt message under -q: {}",
        stderr(&o)
    );
    // When `run` has returned, the trace has ended (its lock is gone) and
    // the tally it saved is complete.
    assert!(
        !lock.exists(),
        "the trace stage was still running after `run` returned"
    );
    let t = tally::read_tally_file(&d.join("r/scene.tally")).unwrap();
    assert!(t.photons() > 0 && t.photons() % 500 == 0);
}
