//! End-to-end tests of `stokes merge` and `stokes trace` in temporary
//! directories: byte-identical results across threads, shards, interruption
//! and growth, and clear refusals (exit 2) of foreign, damaged, other-version
//! and other-scene tallies.

#[path = "../../trace/tests/runner_support/mod.rs"]
mod runner_support;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use runner_support::*;
use tally::Tally;
use tally::{read_tally_file, write_tally_bytes, write_tally_file};
use trace::runner::Shard;

/// A small bulk-scattering scene; its `.spectra` file is made by `stokes
/// spectra` (trace checks that it was made from this scene), and these
/// tests need no `stokes mesh` (`--geometry analytic`).
const SCENE: &str = r#"
name = "runner-test"
[grid]
min_nm = 400
max_nm = 700
step_nm = 20
[source]
shape = "square"
size_mm = [1.0, 1.0]
emission = "lambertian"
spectrum = { gaussian = { peak_nm = 450, fwhm_nm = 20 } }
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
[[cap.components]]
kind = "bulk"
scattering_per_mm = 10.0
anisotropy = 0.5
absorption_per_mm = 0.5
[tally]
pixels = 16
central_zone_mm = [1.0, 1.0]
angle_bins = 6
[run]
photons = 4000
seed = 1
"#;

/// A temp dir holding `scene.toml` and `scene.spectra`.
fn scene_dir() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("scene.toml"), SCENE).unwrap();
    ok(stokes(
        &["spectra", "scene.toml", "-o", "scene.spectra"],
        dir.path(),
    ));
    dir
}

/// `stokes trace scene.toml --geometry analytic -o OUT` plus `extra`.
fn trace(dir: &Path, out: &str, extra: &[&str]) -> Output {
    let mut args = vec![
        "trace",
        "scene.toml",
        "--geometry",
        "analytic",
        "--spectra",
        "scene.spectra",
        "-o",
        out,
    ];
    args.extend_from_slice(extra);
    stokes(&args, dir)
}

fn ok(o: Output) -> Output {
    assert!(
        o.status.success(),
        "exit {:?}: {}",
        o.status.code(),
        stderr(&o)
    );
    o
}

fn stokes(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stokes"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run stokes")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn fake_shards(dir: &Path) -> (Vec<u8>, Vec<PathBuf>) {
    let one = write_tally_bytes(&run(Tally::new(header(9, 100)), 3_000, Shard::ALL, 1));
    let paths = (0..3)
        .map(|i| {
            let t = run(
                Tally::new(header(9, 100)),
                3_000,
                Shard { index: i, count: 3 },
                1,
            );
            let p = dir.join(format!("s{i}.tally"));
            write_tally_file(&p, &t).unwrap();
            p
        })
        .collect();
    (one, paths)
}

#[test]
fn merge_of_three_shards_is_byte_identical_to_one_run() {
    let dir = tempfile::tempdir().unwrap();
    let (one, _) = fake_shards(dir.path());
    let o = stokes(
        &[
            "merge",
            "s2.tally",
            "s0.tally",
            "s1.tally",
            "-o",
            "all.tally",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::read(dir.path().join("all.tally")).unwrap() == one);
    assert!(stderr(&o).contains("batches 0..30"), "{}", stderr(&o));

    // Two of three: a valid tally with a gap, said so.
    let o = stokes(
        &["merge", "s0.tally", "s2.tally", "-o", "part.tally"],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("gaps"), "{}", stderr(&o));
    assert_eq!(
        read_tally_file(&dir.path().join("part.tally"))
            .unwrap()
            .photons(),
        2_000
    );
}

#[test]
fn merge_refuses_other_scenes_overlaps_and_bad_files_by_name() {
    let dir = tempfile::tempdir().unwrap();
    fake_shards(dir.path());
    let mut h = header(9, 100);
    h.scene_hash[3] ^= 0xff;
    write_tally_file(
        &dir.path().join("other.tally"),
        &run(Tally::new(h), 3_000, Shard { index: 1, count: 3 }, 1),
    )
    .unwrap();
    let bytes = std::fs::read(dir.path().join("s1.tally")).unwrap();
    std::fs::write(dir.path().join("cut.tally"), &bytes[..bytes.len() - 100]).unwrap();
    let mut flipped = bytes.clone();
    flipped[bytes.len() / 2] ^= 4;
    std::fs::write(dir.path().join("flipped.tally"), &flipped).unwrap();
    // A version from the future (this build writes 2 and reads 1 and 2).
    // A version newer than this build reads.
    let mut newer = bytes.clone();
    newer[8..12].copy_from_slice(&(tally::TALLY_FORMAT_VERSION + 1).to_le_bytes());
    std::fs::write(dir.path().join("newer.tally"), &newer).unwrap();
    let newer_version = format!("version {}", tally::TALLY_FORMAT_VERSION + 1);
    let reads = format!("reads version {}", tally::TALLY_FORMAT_VERSION);
    std::fs::write(
        dir.path().join("foreign.tally"),
        b"ply\nformat ascii 1.0\nend_header\n",
    )
    .unwrap();

    for (input, needles) in [
        (
            "other.tally",
            &["other.tally", "cannot be merged", "scene hash"][..],
        ),
        ("s0.tally", &["s0.tally", "batch 0 is already"][..]),
        ("cut.tally", &["cut.tally", "truncated"][..]),
        ("flipped.tally", &["flipped.tally", "checksum"][..]),
        (
            "newer.tally",
            &["newer.tally", newer_version.as_str(), reads.as_str()][..],
        ),
        (
            "foreign.tally",
            &["foreign.tally", "not a stokes tally"][..],
        ),
        ("missing.tally", &["missing.tally"][..]),
    ] {
        let o = stokes(&["merge", "s0.tally", input, "-o", "out.tally"], dir.path());
        assert_eq!(o.status.code(), Some(2), "{input}: {}", stderr(&o));
        let e = stderr(&o);
        for n in needles {
            assert!(e.contains(n), "{input}: `{n}` not in: {e}");
        }
        assert!(!e.contains("panicked"), "{e}");
        assert!(
            !dir.path().join("out.tally").exists(),
            "{input}: no output on error"
        );
    }
}

#[test]
fn trace_is_byte_identical_across_threads_shards_and_growth() {
    let dir = scene_dir();
    let d = dir.path();
    let common = ["--photons", "4000", "--batch-photons", "200"];
    ok(trace(
        d,
        "t1.tally",
        &[&common[..], &["--threads", "1"]].concat(),
    ));
    let one = std::fs::read(d.join("t1.tally")).unwrap();
    let t = read_tally_file(&d.join("t1.tally")).unwrap();
    assert_eq!(t.photons(), 4000);
    assert_eq!(t.batches.len(), 20);
    // Conservation survives the file: every photon in one bucket.
    assert_eq!(t.totals.buckets.iter().sum::<u64>(), 4000);
    // The sidecar, not the tally, holds time, threads and host.
    let info = tally::read_run_sidecar(&d.join("t1.tally"))
        .unwrap()
        .expect("t1.tally.run.json");
    assert_eq!(
        (info.threads, info.photons_total, info.photons_last_run),
        (1, 4000, 4000)
    );
    assert!(info.elapsed_s > 0.0 && info.photons_per_s > 0.0);

    ok(trace(
        d,
        "t2.tally",
        &[&common[..], &["--threads", "2"]].concat(),
    ));
    assert!(
        std::fs::read(d.join("t2.tally")).unwrap() == one,
        "2 threads differ from 1"
    );

    for i in 0..3 {
        let shard = format!("{i}/3");
        ok(trace(
            d,
            &format!("s{i}.tally"),
            &[&common[..], &["--shard", &shard]].concat(),
        ));
    }
    ok(stokes(
        &["merge", "s0.tally", "s1.tally", "s2.tally", "-o", "m.tally"],
        d,
    ));
    assert!(
        std::fs::read(d.join("m.tally")).unwrap() == one,
        "3 merged shards differ from one run"
    );

    // A smaller run first, then continued to 4000 photons.
    ok(trace(
        d,
        "g.tally",
        &["--photons", "1000", "--batch-photons", "200"],
    ));
    assert_eq!(read_tally_file(&d.join("g.tally")).unwrap().photons(), 1000);
    let o = ok(trace(d, "g.tally", &["--photons", "4000"])); // batch size from the tally
    assert!(stderr(&o).contains("(1000 before)"), "{}", stderr(&o));
    assert!(
        std::fs::read(d.join("g.tally")).unwrap() == one,
        "grown run differs"
    );
    // Nothing left to do: said so, file unchanged.
    let o = ok(trace(d, "g.tally", &["--photons", "4000"]));
    assert!(stderr(&o).contains("nothing to trace"), "{}", stderr(&o));
    assert!(std::fs::read(d.join("g.tally")).unwrap() == one);
}

#[test]
fn trace_refuses_a_tally_of_another_run_by_name() {
    let dir = scene_dir();
    let d = dir.path();
    ok(trace(d, "a.tally", &["--photons", "400"]));
    let before = std::fs::read(d.join("a.tally")).unwrap();
    for (extra, needle) in [
        (&["--photons", "800", "--seed", "2"][..], "seed (1 vs 2)"),
        (
            &["--photons", "800", "--mode", "poly"][..],
            "mode (mono vs poly)",
        ),
        (
            &["--photons", "800", "--set", "cap.height_mm=0.3"][..],
            "scene hash",
        ),
        (
            &["--photons", "800", "--batch-photons", "50"][..],
            "photons per batch",
        ),
    ] {
        let o = trace(d, "a.tally", extra);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {}", stderr(&o));
        let e = stderr(&o);
        assert!(
            e.contains("a.tally") && e.contains(needle) && e.contains("Delete it"),
            "{extra:?}: {e}"
        );
        assert!(
            std::fs::read(d.join("a.tally")).unwrap() == before,
            "a refused run leaves the tally alone"
        );
    }
    // A foreign or damaged file at -o is not overwritten either.
    std::fs::write(d.join("x.tally"), b"not a tally").unwrap();
    let o = trace(d, "x.tally", &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("x.tally") && stderr(&o).contains("not a stokes tally"),
        "{}",
        stderr(&o)
    );
    assert_eq!(std::fs::read(d.join("x.tally")).unwrap(), b"not a tally");
    // Missing inputs name the file and the fix.
    let o = stokes(
        &[
            "trace",
            "scene.toml",
            "--geometry",
            "analytic",
            "-o",
            "y.tally",
        ],
        d,
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("y.spectra") && stderr(&o).contains("stokes spectra"),
        "{}",
        stderr(&o)
    );
}

/// Starts a long trace, waits until its first checkpoint is on disk, sends
/// `signal`, and returns the exit status.
fn interrupt_after_checkpoint(d: &Path, out: &str, signal: &str) -> std::process::ExitStatus {
    let mut child = Command::new(env!("CARGO_BIN_EXE_stokes"))
        .args([
            "trace",
            "scene.toml",
            "--geometry",
            "analytic",
            "--spectra",
            "scene.spectra",
            "-o",
            out,
        ])
        .args([
            "--photons",
            "400000000",
            "--batch-photons",
            "500",
            "--threads",
            "2",
            "--checkpoint-s",
            "0.2",
        ])
        .current_dir(d)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let path = d.join(out);
    let t0 = std::time::Instant::now();
    while !path.exists() {
        assert!(t0.elapsed().as_secs() < 30, "no checkpoint after 30 s");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    std::thread::sleep(std::time::Duration::from_millis(300));
    let k = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(k.success());
    child.wait().unwrap()
}

/// Continues an interrupted tally to cover batches 0..=max and checks it is
/// byte-identical to one uninterrupted run of that many photons.
fn resume_and_compare(d: &Path, out: &str) {
    let t = read_tally_file(&d.join(out)).expect("the tally left behind is intact");
    assert!(t.photons() > 0 && t.photons() < 1_000_000_000);
    let max = *t.batch_indices().last().unwrap();
    let photons = ((max + 1) * 500).to_string();
    ok(trace(d, out, &["--photons", &photons, "--threads", "1"]));
    ok(trace(
        d,
        "direct.tally",
        &[
            "--photons",
            &photons,
            "--batch-photons",
            "500",
            "--threads",
            "2",
        ],
    ));
    assert!(
        std::fs::read(d.join(out)).unwrap() == std::fs::read(d.join("direct.tally")).unwrap(),
        "{out}: resumed tally differs from one run of {photons} photons"
    );
    std::fs::remove_file(d.join("direct.tally")).unwrap();
}

#[test]
fn ctrl_c_saves_and_exits_130_then_resumes_identically() {
    let dir = scene_dir();
    let status = interrupt_after_checkpoint(dir.path(), "int.tally", "-INT");
    assert_eq!(status.code(), Some(130), "{status:?}");
    resume_and_compare(dir.path(), "int.tally");
}

#[test]
fn kill_9_leaves_the_last_checkpoint_intact() {
    let dir = scene_dir();
    let status = interrupt_after_checkpoint(dir.path(), "k.tally", "-KILL");
    assert_eq!(status.code(), None, "killed by a signal");
    // No temporary file is mistaken for the tally; the tally reads back.
    resume_and_compare(dir.path(), "k.tally");
}

#[test]
fn trace_in_the_mesh_of_stokes_mesh_with_default_paths() {
    let dir = scene_dir();
    let d = dir.path();
    ok(stokes(&["mesh", "scene.toml", "-o", "scene.ply"], d));
    // -o defaults to scene.tally here; --spectra and --mesh to scene.spectra / scene.ply.
    // 3200 photons = 32 default batches of 100.
    ok(stokes(
        &["trace", "scene.toml", "--photons", "3200", "--threads", "2"],
        d,
    ));
    let t = read_tally_file(&d.join("scene.tally")).unwrap();
    assert_eq!(t.photons(), 3200);
    assert_eq!(t.totals.buckets.iter().sum::<u64>(), 3200);
    // The image spans the cap's top face (radius 1.25 mm), from the mesh.
    for h in t.header.layout.image_half_extent_mm {
        assert!((h - 1.25).abs() < 1e-9, "{h}");
    }
    // Mesh and analytic geometry are different runs: not mixed.
    let o = trace(d, "scene.tally", &["--photons", "4000"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("scene hash"), "{}", stderr(&o));
    // A changed mesh is another run too.
    let mut ply = std::fs::read(d.join("scene.ply")).unwrap();
    ok(stokes(
        &[
            "mesh",
            "scene.toml",
            "-o",
            "fine.ply",
            "--set",
            "cap.segments=96",
        ],
        d,
    ));
    let o = stokes(
        &[
            "trace",
            "scene.toml",
            "--mesh",
            "fine.ply",
            "--photons",
            "4000",
        ],
        d,
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("scene hash"), "{}", stderr(&o));
    // A damaged mesh is refused by name.
    ply.truncate(ply.len() / 2);
    std::fs::write(d.join("bad.ply"), &ply).unwrap();
    let o = stokes(
        &[
            "trace",
            "scene.toml",
            "--mesh",
            "bad.ply",
            "--spectra",
            "scene.spectra",
            "-o",
            "bad.tally",
        ],
        d,
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("bad.ply"), "{}", stderr(&o));
}

/// On demand (`cargo test --release -p stokes --test trace_cli -- --ignored
/// --nocapture thread_scaling`): photons/s with 1 and 2 threads on a
/// reference-like bulk cap (μs = 25 /mm, g = 0.87, like the 12 % phosphor).
/// Set STOKES_BENCH_SCENE / STOKES_BENCH_SPECTRA to measure another scene
/// (e.g. the reference white LED and its `.spectra`).
#[test]
#[ignore]
fn thread_scaling() {
    let dir = scene_dir();
    let d = dir.path();
    let (scene, spectra) = match (
        std::env::var("STOKES_BENCH_SCENE"),
        std::env::var("STOKES_BENCH_SPECTRA"),
    ) {
        (Ok(s), Ok(p)) => (s, p),
        _ => {
            let s = SCENE
                .replace("scattering_per_mm = 10.0", "scattering_per_mm = 25.0")
                .replace("anisotropy = 0.5", "anisotropy = 0.87");
            std::fs::write(d.join("bench.toml"), s).unwrap();
            ok(stokes(&["spectra", "bench.toml", "-o", "bench.spectra"], d));
            ("bench.toml".to_string(), "bench.spectra".to_string())
        }
    };
    let photons = std::env::var("STOKES_BENCH_PHOTONS").unwrap_or_else(|_| "200000".into());
    let mut rate = Vec::new();
    for threads in ["1", "2"] {
        let out = format!("bench{threads}.tally");
        let o = stokes(
            &[
                "trace",
                &scene,
                "--geometry",
                "analytic",
                "--spectra",
                &spectra,
                "-o",
                &out,
                "--photons",
                &photons,
                "--threads",
                threads,
            ],
            d,
        );
        assert!(o.status.success(), "{}", stderr(&o));
        let info = tally::read_run_sidecar(&d.join(&out))
            .unwrap()
            .expect("the sidecar");
        let r = info.photons_per_s;
        println!(
            "{threads} thread(s): {r:.0} photons/s ({} s)",
            info.elapsed_s
        );
        rate.push(r);
    }
    println!("speed-up 2 vs 1 thread: {:.2}x", rate[1] / rate[0]);
    assert!(
        std::fs::read(d.join("bench1.tally")).unwrap()
            == std::fs::read(d.join("bench2.tally")).unwrap()
    );
}
