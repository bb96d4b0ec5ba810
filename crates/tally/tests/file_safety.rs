//! The tally file's safety: writes that follow no planted symlink, clean up
//! after killed runs and work for any file name; all-or-nothing sets; one
//! writer per tally; and a tally whose checksum is valid but whose content
//! is not is refused on read.

mod support;

use std::path::Path;

use support::*;
use tally::{
    companion_path, read_tally, sidecar_path, write_atomic, write_atomic_set, write_tally_bytes,
    Tally, TallyFileError, TallyLock, TEMP_PREFIX,
};

fn small_tally() -> Tally {
    filled(Tally::new(header(9, 100)), 1_000, Shard::ALL)
}

/// Re-encodes a tally after `edit` (so its checksum is valid again).
fn edited(edit: impl FnOnce(&mut Tally)) -> Result<Tally, TallyFileError> {
    let mut t = small_tally();
    edit(&mut t);
    read_tally(&write_tally_bytes(&t))
}

fn corrupt_message(r: Result<Tally, TallyFileError>) -> String {
    match r {
        Err(e @ TallyFileError::Corrupt(_)) => e.to_string(),
        other => panic!("expected a damaged-tally error, got {other:?}"),
    }
}

#[test]
fn a_planted_symlink_at_the_old_temporary_name_redirects_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let victim = dir.path().join("victim.txt");
    std::fs::write(&victim, b"precious").unwrap();
    let out = dir.path().join("out.spectra");
    // The temporary name of earlier versions: `.<name>.tmp.<pid>`.
    let planted = dir
        .path()
        .join(format!(".out.spectra.tmp.{}", std::process::id()));
    std::os::unix::fs::symlink(&victim, &planted).unwrap();
    write_atomic(&out, b"new bytes").unwrap();
    assert_eq!(std::fs::read(&victim).unwrap(), b"precious");
    assert_eq!(std::fs::read(&out).unwrap(), b"new bytes");
    // Only the output (and the planted link) are there: no temporary left.
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 3, "{names:?}");
}

#[test]
fn stale_temporaries_of_killed_runs_are_removed_and_live_ones_kept() {
    let dir = tempfile::tempdir().unwrap();
    let stale = dir.path().join(format!("{TEMP_PREFIX}killedrun123.tmp"));
    let live = dir.path().join(format!("{TEMP_PREFIX}liverun45678.tmp"));
    let two_minutes_ago = std::time::SystemTime::now() - std::time::Duration::from_secs(120);
    for p in [&stale, &live] {
        let f = std::fs::File::create(p).unwrap();
        f.set_modified(two_minutes_ago).unwrap();
    }
    // A writer still holds `live` (as a running stokes holds its temporary).
    let holder = std::fs::File::open(&live).unwrap();
    holder.lock().unwrap();
    write_atomic(&dir.path().join("a.json"), b"{}\n").unwrap();
    assert!(!stale.exists(), "a stale temporary file was left");
    assert!(
        live.exists(),
        "a temporary file of a live writer was removed"
    );
}

#[test]
fn any_name_the_file_system_accepts_works_with_its_sidecar_and_lock() {
    let dir = tempfile::tempdir().unwrap();
    let name = format!("{}.tally", "n".repeat(249)); // 255 bytes: the longest name
    let path = dir.path().join(&name);
    tally::write_tally_file(&path, &small_tally()).unwrap();
    assert_eq!(tally::read_tally_file(&path).unwrap(), small_tally());
    let side = sidecar_path(&path);
    assert!(side.file_name().unwrap().len() <= 255);
    assert_ne!(
        side,
        companion_path(
            &dir.path().join(format!("{}.tally", "m".repeat(249))),
            ".run.json"
        )
    );
    write_atomic(&side, b"{}\n").unwrap();
    let _lock = TallyLock::acquire(&path, "test").unwrap();
    // Short names keep the plain suffix.
    assert_eq!(
        sidecar_path(Path::new("d/scene.tally")),
        Path::new("d/scene.tally.run.json")
    );
}

#[test]
fn a_set_of_files_is_written_all_or_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a.csv");
    std::fs::write(&a, b"old").unwrap();
    let files = vec![
        (a.clone(), b"new".to_vec()),
        (dir.path().join("missing/b.csv"), b"new".to_vec()),
    ];
    assert!(write_atomic_set(&files).is_err());
    assert_eq!(
        std::fs::read(&a).unwrap(),
        b"old",
        "a failed set replaced a file"
    );
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        1,
        "a temporary file was left"
    );
    write_atomic_set(&files[..1]).unwrap();
    assert_eq!(std::fs::read(&a).unwrap(), b"new");
}

#[test]
fn one_writer_per_tally_and_the_second_is_told_who() {
    let dir = tempfile::tempdir().unwrap();
    let t = dir.path().join("x.tally");
    let lock = TallyLock::acquire(&t, "pid 4242 on testhost").unwrap();
    match TallyLock::acquire(&t, "pid 1 on other") {
        Err(e @ TallyFileError::Locked { .. }) => {
            let m = e.to_string();
            assert!(
                m.contains("pid 4242 on testhost") && m.contains("x.tally"),
                "{m}"
            );
        }
        other => panic!("a second writer got {other:?}"),
    }
    drop(lock);
    assert!(
        !tally::lock_path(&t).exists(),
        "the lock file outlived its holder"
    );
    TallyLock::acquire(&t, "pid 1 on other").expect("free again after the holder ended");
}

#[test]
fn a_tally_with_a_valid_checksum_but_impossible_content_is_refused() {
    assert!(edited(|_| {}).is_ok());
    let m = corrupt_message(edited(|t| t.batches[3].face_spectra[0][2] = f64::NAN));
    assert!(m.contains("batch 3") && m.contains("finite"), "{m}");
    let m = corrupt_message(edited(|t| t.batches[1].center_spectrum[0] = f64::INFINITY));
    assert!(m.contains("batch 1"), "{m}");
    let m = corrupt_message(edited(|t| t.batches[0].face_spectra[1][0] = -1.0));
    assert!(m.contains("negative"), "{m}");
    // Buckets that do not sum to the photon count (totals and batch alike).
    let m = corrupt_message(edited(|t| {
        t.batches[2].buckets[0] += 1;
        t.totals.buckets[0] += 1;
    }));
    assert!(m.contains("buckets"), "{m}");
    let m = corrupt_message(edited(|t| {
        t.batches[2].buckets[6] += 5;
        t.batches[2].photons += 5;
        t.totals.buckets[6] += 5;
        t.totals.photons += 5;
    }));
    assert!(m.contains("batch 2") && m.contains("photons"), "{m}");
    // A batch index no run can have.
    let m = corrupt_message(edited(|t| {
        t.batches.last_mut().unwrap().batch_index = u64::MAX
    }));
    assert!(m.contains("out of range"), "{m}");
    // Zero pixels (an image analysis would divide by).
    let m = corrupt_message(edited(|t| {
        t.header.layout.pixels = 0;
        t.totals.image.clear();
    }));
    assert!(m.contains("0 pixels"), "{m}");
    let m = corrupt_message(edited(|t| t.header.power_in_w = f64::NAN));
    assert!(m.contains("finite"), "{m}");
}
