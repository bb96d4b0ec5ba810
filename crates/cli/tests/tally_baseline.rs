//! Today's scenes trace to the same photons as before: the content of the
//! tally (totals and per-batch records, not the header or the file layout)
//! of every scene in `data/scenes` and of the CLI tests' tiny scene is
//! hashed and compared with the hash recorded at the commit before the
//! Part II work began (e50b999). A change of the transport, the sampling
//! order, the optics preprocessing or the geometry that moves a single
//! photon fails here; a change of the tally *file format* does not.
//!
//! To re-record after an intended change of the physics, run the test with
//! `STOKES_PRINT_BASELINE=1` and paste the printed hashes — and say why in
//! the commit.

mod common;

use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};
use trace::tally::Tally;

/// SHA-256 over the tally's photon content, in a fixed order: totals
/// (photons, buckets, events, face spectra, central zone, image, angular),
/// then every batch record (index, photons, buckets, events, face spectra,
/// central zone), all little-endian.
fn content_hash(t: &Tally) -> String {
    let mut h = Sha256::new();
    let tot = &t.totals;
    h.update(tot.photons.to_le_bytes());
    for v in tot.buckets.iter().chain(tot.events.iter()) {
        h.update(v.to_le_bytes());
    }
    for s in tot.face_spectra.iter().chain([&tot.center_spectrum, &tot.image, &tot.angular]) {
        for v in s {
            h.update(v.to_le_bytes());
        }
    }
    for b in &t.batches {
        h.update(b.batch_index.to_le_bytes());
        h.update(b.photons.to_le_bytes());
        for v in b.buckets.iter().chain(b.events.iter()) {
            h.update(v.to_le_bytes());
        }
        for s in b.face_spectra.iter().chain([&b.center_spectrum]) {
            for v in s {
                h.update(v.to_le_bytes());
            }
        }
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Traces `scene` with `stokes run` and returns the content hash.
fn traced(scene: &Path, extra: &[&str]) -> String {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let mut args: Vec<String> = vec![
        "run".into(),
        scene.display().to_string(),
        "-o".into(),
        out.display().to_string(),
        "--threads".into(),
        "1".into(),
        "-q".into(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let o = common::stokes(&args);
    assert!(o.status.success(), "stokes {args:?} failed: {}", String::from_utf8_lossy(&o.stderr));
    let t = trace::tally_file::read_tally_file(&out.join("scene.tally")).unwrap();
    content_hash(&t)
}

struct Case {
    name: &'static str,
    scene: PathBuf,
    extra: &'static [&'static str],
    hash: &'static str,
}

#[test]
fn todays_scenes_trace_to_the_same_photons() {
    let tiny_dir = tempfile::tempdir().unwrap();
    let tiny = tiny_dir.path().join("tiny.toml");
    std::fs::write(&tiny, common::TINY).unwrap();
    let scenes = repo().join("data/scenes");
    let cases = [
        Case {
            name: "white-led mono 12 %",
            scene: scenes.join("white-led.toml"),
            extra: &["--photons", "20000", "--concentration", "0.12"],
            hash: "0791b9a9dc88147dd06787c5f9ea6bed720e8840c0ad77510d591d678829e4c9",
        },
        Case {
            name: "white-led poly 12 %",
            scene: scenes.join("white-led.toml"),
            extra: &["--photons", "4000", "--concentration", "0.12", "--mode", "poly"],
            hash: "a1a7487862256eb2df02d5647edc6925a9c7dcfcaf73960f9d9d96625031ff77",
        },
        Case {
            name: "white-led mono 0 %",
            scene: scenes.join("white-led.toml"),
            extra: &["--photons", "20000", "--concentration", "0"],
            hash: "f5ff20d0e2ab690381c98cdacd845a1aeb1f26a0102d3b03a53b615bd2fa9ebd",
        },
        Case {
            name: "white-led-kasha mono",
            scene: scenes.join("white-led-kasha.toml"),
            extra: &["--photons", "20000"],
            hash: "78d1baa67afec58a4cfbaa298721aa4ae7dc2b9b9930dc80dad0a3256f5b99db",
        },
        Case { name: "tiny mono", scene: tiny.clone(), extra: &[], hash: "5f536abd44937698803ff6347ce7a60515bf6428fe1df55dd1299b7c18b30b07" },
        Case { name: "tiny poly", scene: tiny.clone(), extra: &["--mode", "poly"], hash: "a5329a7dbef5bcdeb7ab6961edc8e55e6f93c70138f327863b8b9259e832915e" },
    ];
    let print = std::env::var_os("STOKES_PRINT_BASELINE").is_some();
    let mut wrong = Vec::new();
    for c in &cases {
        let got = traced(&c.scene, c.extra);
        if print {
            println!("{}: {got}", c.name);
        } else if got != c.hash {
            wrong.push(format!("{}: recorded {}, now {got}", c.name, c.hash));
        }
    }
    assert!(wrong.is_empty(), "tally content changed:\n{}", wrong.join("\n"));
}
