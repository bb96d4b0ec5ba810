//! Today's scenes trace to the same photons as before: the content of the
//! tally (totals and per-batch records, not the header or the file layout)
//! of every scene in `data/scenes` and of the CLI tests' tiny scene is
//! hashed and compared with the hash recorded at the commit before the
//! Part II work began (e50b999); the mesh, example-scene, Kasha-poly and
//! Percus–Yevick cases were recorded at 261121f, before the house refactor
//! (the two Percus–Yevick cases, white-led and particles-lognormal, re-recorded after the fix of its σ_sca ratio:
//! ∫ i dμ exactly instead of by the trapezoid on the i·S nodes). A change of the transport, the sampling
//! order, the optics preprocessing or the geometry that moves a single
//! photon fails here; a change of the tally *file format* does not.
//!
//! To re-record after an intended change of the physics, run the test with
//! `STOKES_PRINT_BASELINE=1` and paste the printed hashes — and say why in
//! the commit.

mod common;

use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};
use tally::Tally;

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
    for s in tot
        .face_spectra
        .iter()
        .chain([&tot.center_spectrum, &tot.image, &tot.angular])
    {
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
    assert!(
        o.status.success(),
        "stokes {args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let t = tally::read_tally_file(&out.join("scene.tally")).unwrap();
    content_hash(&t)
}

struct Case {
    name: String,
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
            name: "white-led mono 12 %".into(),
            scene: scenes.join("white-led.toml"),
            extra: &["--photons", "20000", "--concentration", "0.12"],
            hash: "0791b9a9dc88147dd06787c5f9ea6bed720e8840c0ad77510d591d678829e4c9",
        },
        Case {
            name: "white-led poly 12 %".into(),
            scene: scenes.join("white-led.toml"),
            extra: &[
                "--photons",
                "4000",
                "--concentration",
                "0.12",
                "--mode",
                "poly",
            ],
            hash: "a1a7487862256eb2df02d5647edc6925a9c7dcfcaf73960f9d9d96625031ff77",
        },
        Case {
            name: "white-led mono 0 %".into(),
            scene: scenes.join("white-led.toml"),
            extra: &["--photons", "20000", "--concentration", "0"],
            hash: "f5ff20d0e2ab690381c98cdacd845a1aeb1f26a0102d3b03a53b615bd2fa9ebd",
        },
        Case {
            name: "white-led-kasha mono".into(),
            scene: scenes.join("white-led-kasha.toml"),
            extra: &["--photons", "20000"],
            hash: "78d1baa67afec58a4cfbaa298721aa4ae7dc2b9b9930dc80dad0a3256f5b99db",
        },
        Case {
            name: "tiny mono".into(),
            scene: tiny.clone(),
            extra: &[],
            hash: "5f536abd44937698803ff6347ce7a60515bf6428fe1df55dd1299b7c18b30b07",
        },
        Case {
            name: "tiny poly".into(),
            scene: tiny.clone(),
            extra: &["--mode", "poly"],
            hash: "a5329a7dbef5bcdeb7ab6961edc8e55e6f93c70138f327863b8b9259e832915e",
        },
        Case {
            name: "white-led mesh mono".into(),
            scene: scenes.join("white-led.toml"),
            extra: &["--photons", "5000", "--geometry", "mesh"],
            hash: "55856a6816282655d482eee6202e983a2fba815560aa5c4f33f5cea31ede0da8",
        },
        Case {
            name: "white-led mesh poly".into(),
            scene: scenes.join("white-led.toml"),
            extra: &["--photons", "2000", "--geometry", "mesh", "--mode", "poly"],
            hash: "27bf704f79c7a6486e17306368bf6c1c687ae9724c37299ade1daf99c929a76d",
        },
        Case {
            name: "white-led-kasha poly".into(),
            scene: scenes.join("white-led-kasha.toml"),
            extra: &["--photons", "2000", "--mode", "poly"],
            hash: "d19c78c73ad6166a68f28c7ebd4e11f7cf27a65ba1956d7d6c21cbff2a50f356",
        },
        Case {
            name: "white-led percus-yevick mono".into(),
            scene: scenes.join("white-led.toml"),
            extra: &[
                "--photons",
                "5000",
                "--set",
                "cap.components.0.dependent_scattering=percus-yevick",
            ],
            hash: "c79619d8071435491f968c265891cfafbae46882a5645ef81db2d30eb2225e0c",
        },
    ];
    // Every example scene, in both modes (recorded at 261121f, before the
    // house refactor of the transport).
    let examples: &[(&str, &str, &str)] = &[
        (
            "box-bulk-diffuser.toml",
            "mono",
            "7127327f85501a20a1eefa160c6b0b0d805d58901b701679e695e282b2b1127c",
        ),
        (
            "box-bulk-diffuser.toml",
            "poly",
            "f45e0a5347414932b2ca44c2f908895e65cc5e8fc7af38783d05239d9e9b859a",
        ),
        (
            "cylinder-particles-eem.toml",
            "mono",
            "a234f319c748cd1f85276b449d31c7e0c7332ae43785443fa702d57e637d7268",
        ),
        (
            "cylinder-particles-eem.toml",
            "poly",
            "1bb8cb89168b18128e24b79e5b7b5f4af1169f4233b4a42050d6e53972ec083e",
        ),
        (
            "dome-particles-kasha.toml",
            "mono",
            "c3ed4e669aaccc1df8a6d9f75b54c78f62080b1678e150707f67055d529e8f5e",
        ),
        (
            "dome-particles-kasha.toml",
            "poly",
            "977a58b8b7589e338007cf5603bdd59431623276aed7485bdc4cc6050bcd5e2c",
        ),
        (
            "mesh-frustum.toml",
            "mono",
            "deeb0ea32461718a63c6dcc4c23faf52440edfd3a4746dd7981f102a152dff61",
        ),
        (
            "mesh-frustum.toml",
            "poly",
            "303b48e09d48622b565d28e245a048754139a743873a66e1fa22665ae04b8580",
        ),
        (
            "particles-histogram.toml",
            "mono",
            "41b4fbd4b4e8f560ef32afa7d28be9e09625d4ea63fa78d3276e4991b5f78b94",
        ),
        (
            "particles-histogram.toml",
            "poly",
            "c8683501815c5bf4aa638b0c6ea6e4a2619cb7bf68b28f2df7ca5d9828888688",
        ),
        (
            "particles-lognormal.toml",
            "mono",
            "9e2a99c997853f9dbfabda89e8b790dd6e904d18968b57c8f027f26693f5b8ea",
        ),
        (
            "particles-lognormal.toml",
            "poly",
            "30e345ee965d59778dfd1757bb8a732e89a6b259b998e0adb9e2e536b231a5d0",
        ),
    ];
    let mut cases = Vec::from(cases);
    for (file, mode, hash) in examples {
        cases.push(Case {
            name: format!("example {file} {mode}"),
            scene: scenes.join("examples").join(file),
            extra: if *mode == "poly" {
                &["--photons", "2000", "--mode", "poly"]
            } else {
                &["--photons", "5000", "--mode", "mono"]
            },
            hash,
        });
    }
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
    assert!(
        wrong.is_empty(),
        "tally content changed:\n{}",
        wrong.join("\n")
    );
}
