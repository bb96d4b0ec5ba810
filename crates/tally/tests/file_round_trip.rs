//! The tally file: round trip, conservation through it, and refusal of
//! foreign, truncated, corrupted, other-version and other-scene files.

mod support;

use support::*;
use tally::{from_fixed, Tally, TallyError, N_BUCKETS};
use tally::{
    read_run_sidecar, read_tally, read_tally_file, sidecar_path, write_run_sidecar,
    write_tally_bytes, write_tally_file, RunInfo, TallyFileError, TALLY_FORMAT_VERSION,
};

fn sample() -> Tally {
    filled(Tally::new(header(5, 250)), 5_000, Shard::ALL)
}

#[test]
fn round_trip_is_exact_and_conserves_photons() {
    let t = sample();
    let bytes = write_tally_bytes(&t);
    let back = read_tally(&bytes).unwrap();
    assert_eq!(back, t);
    assert!(write_tally_bytes(&back) == bytes);

    // Every launched photon is in exactly one bucket, in total and per batch.
    assert_eq!(back.totals.buckets.iter().sum::<u64>(), back.totals.photons);
    assert_eq!(back.totals.photons, 5_000);
    for b in &back.batches {
        assert_eq!(b.buckets.iter().sum::<u64>(), b.photons);
    }
    // Fixed-point totals equal the sum of the f64 batch spectra to within the
    // rounding of each batch (≤ 0.5 / 2^32 per batch and bin).
    let tol = back.batches.len() as f64 * 0.5 / 2f64.powi(32) + 1e-9;
    for f in 0..3 {
        for k in 0..8 {
            let batch_sum: f64 = back.batches.iter().map(|b| b.face_spectra[f][k]).sum();
            let total = from_fixed(back.totals.face_spectra[f][k]);
            assert!(
                (total - batch_sum).abs() <= tol,
                "face {f} bin {k}: {total} vs {batch_sum}"
            );
        }
    }
    // Exit buckets hold the photons the face spectra carry: the fake gives
    // each escape a weight in [0.5, 1.5), mean 1.
    let top_photons: f64 = (0..8)
        .map(|k| from_fixed(back.totals.face_spectra[0][k]))
        .sum();
    let n_top = back.totals.buckets[0] as f64;
    // σ of the mean of U(0.5, 1.5) is 1/sqrt(12 n); 5σ.
    assert!(
        (top_photons / n_top - 1.0).abs() < 5.0 / (12.0 * n_top).sqrt(),
        "{}",
        top_photons / n_top
    );
    // The image holds exactly the top exits inside it (here the whole face).
    let image: f64 = back.totals.image.iter().map(|&v| from_fixed(v)).sum();
    assert!(
        (image - top_photons).abs() < 1e-6,
        "{image} vs {top_photons}"
    );
    assert_eq!(N_BUCKETS, 7);
}

/// The numpy recipe of the `# Format` docs, replayed in Rust.
#[test]
fn documented_offsets_find_the_image() {
    let t = sample();
    let bytes = write_tally_bytes(&t);
    let word = |off: usize| u64::from_le_bytes(bytes[off..off + 8].try_into().unwrap());
    let (n, p, _a, nb, photons, off_t) =
        (word(16), word(24), word(32), word(40), word(48), word(56));
    assert_eq!((n, p, nb, photons), (8, 4, 20, 5_000));
    let off_image = off_t + 8 * (11 + 4 * n);
    // Every pixel is hit: the dense encoding (0), m = p·p·n values.
    assert_eq!(
        (word(off_image as usize), word(off_image as usize + 8)),
        (0, p * p * n)
    );
    for (i, &v) in t.totals.image.iter().enumerate() {
        assert_eq!(word(off_image as usize + 16 + 8 * i), v);
    }
    assert_eq!(word(off_t as usize), 5_000);
}

fn err_of(bytes: &[u8]) -> TallyFileError {
    read_tally(bytes).expect_err("must be refused")
}

#[test]
fn foreign_truncated_flipped_and_other_version_are_refused() {
    let bytes = write_tally_bytes(&sample());

    let e = err_of(b"ply\nformat binary_little_endian 1.0\n");
    assert!(matches!(e, TallyFileError::Foreign { .. }), "{e}");
    assert!(e.to_string().contains("not a stokes tally"), "{e}");
    assert!(matches!(err_of(b""), TallyFileError::Foreign { .. }));
    let mut spectra = bytes.clone();
    spectra[..8].copy_from_slice(b"STOKESSP");
    assert!(matches!(err_of(&spectra), TallyFileError::Foreign { .. }));

    for cut in [4, 11, 40, 100, bytes.len() / 2, bytes.len() - 1] {
        let e = err_of(&bytes[..cut]);
        assert!(
            matches!(e, TallyFileError::Truncated { .. }),
            "cut {cut}: {e}"
        );
        assert!(e.to_string().contains("truncated"), "{e}");
    }

    // A flipped bit anywhere is caught (checksum, or the size fields).
    let step = (bytes.len() / 97).max(1);
    for pos in (12..bytes.len())
        .step_by(step)
        .chain([bytes.len() - 1, 70, 20])
    {
        let mut b = bytes.clone();
        b[pos] ^= 0x10;
        let e = err_of(&b);
        assert!(
            matches!(
                e,
                TallyFileError::Corrupt(_) | TallyFileError::Truncated { .. }
            ),
            "byte {pos}: {e}"
        );
    }
    let mut b = bytes.clone();
    let mid = b.len() / 2;
    b[mid] ^= 1;
    let e = err_of(&b);
    assert!(e.to_string().contains("checksum"), "{e}");

    let mut b = bytes.clone();
    b[8..12].copy_from_slice(&(TALLY_FORMAT_VERSION + 1).to_le_bytes());
    let e = err_of(&b);
    let msg = e.to_string();
    assert!(
        matches!(e, TallyFileError::UnsupportedVersion { .. }),
        "{msg}"
    );
    assert!(
        msg.contains(&format!("version {}", TALLY_FORMAT_VERSION + 1))
            && msg.contains(&format!("reads version {TALLY_FORMAT_VERSION}")),
        "{msg}"
    );
}

#[test]
fn file_errors_name_the_file_and_writes_are_atomic() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.tally");
    let t = sample();
    write_tally_file(&path, &t).unwrap();
    assert_eq!(read_tally_file(&path).unwrap(), t);
    // Only the tally is left: no temporary files.
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "{names:?}");

    let mut bytes = std::fs::read(&path).unwrap();
    bytes.truncate(bytes.len() - 10);
    std::fs::write(&path, &bytes).unwrap();
    let e = read_tally_file(&path).unwrap_err().to_string();
    assert!(e.contains("a.tally") && e.contains("truncated"), "{e}");
    let e = read_tally_file(&dir.path().join("missing.tally"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing.tally"), "{e}");

    let info = RunInfo {
        elapsed_s: 2.5,
        elapsed_s_last_run: 1.0,
        photons_last_run: 100,
        photons_per_s: 100.0,
        photons_total: 200,
        threads: 2,
        host: "h".into(),
        producer: "p".into(),
    };
    write_run_sidecar(&path, &info).unwrap();
    assert_eq!(sidecar_path(&path), dir.path().join("a.tally.run.json"));
    assert_eq!(read_run_sidecar(&path).unwrap(), Some(info));
    // None when there is no sidecar; an error naming the file when it is not a RunInfo.
    assert_eq!(read_run_sidecar(&dir.path().join("b.tally")).unwrap(), None);
    std::fs::write(dir.path().join("c.tally.run.json"), r#"{"elapsed_s": 1.0}"#).unwrap();
    let e = read_run_sidecar(&dir.path().join("c.tally")).unwrap_err();
    assert!(
        matches!(e, TallyFileError::Sidecar { .. }) && e.to_string().contains("c.tally.run.json"),
        "{e}"
    );
}

#[test]
fn merging_another_scene_seed_or_overlapping_batches_is_refused() {
    let a = filled(
        Tally::new(header(5, 250)),
        2_500,
        Shard { index: 0, count: 2 },
    );
    let b = filled(
        Tally::new(header(5, 250)),
        2_500,
        Shard { index: 1, count: 2 },
    );
    let mut other_scene = header(5, 250);
    other_scene.scene_hash[0] ^= 1;
    let c = filled(Tally::new(other_scene), 2_500, Shard { index: 1, count: 2 });
    let d = filled(
        Tally::new(header(6, 250)),
        2_500,
        Shard { index: 1, count: 2 },
    );
    let mut mono = header(5, 250);
    mono.mode = tally::Mode::Mono;
    let e_ = filled(Tally::new(mono), 2_500, Shard { index: 1, count: 2 });

    let mut m = a.clone();
    let e = m.merge(&c).unwrap_err();
    assert!(
        matches!(e, TallyError::HeaderMismatch(_)) && e.to_string().contains("scene hash"),
        "{e}"
    );
    assert!(m
        .merge(&d)
        .unwrap_err()
        .to_string()
        .contains("seed (5 vs 6)"));
    assert!(m
        .merge(&e_)
        .unwrap_err()
        .to_string()
        .contains("mode (poly vs mono)"));
    assert!(matches!(
        m.merge(&a).unwrap_err(),
        TallyError::DuplicateBatch(0)
    ));
    assert_eq!(m, a, "a refused merge leaves the tally unchanged");
    m.merge(&b).unwrap();
    assert_eq!(m.photons(), 2_500);
}
