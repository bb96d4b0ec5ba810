//! The tally's image block (format version 2): a mostly empty image is
//! written by pixels or by entries and reads back exactly, a full one stays
//! dense, version 1 files (dense, no encoding words) are still read, and
//! sparse indices that are out of order or out of the image are refused.

mod support;

use sha2::{Digest, Sha256};
use support::*;
use tally::Tally;
use tally::{read_tally, write_tally_bytes, TallyFileError};

fn sample() -> Tally {
    filled(Tally::new(header(5, 250)), 5_000, Shard::ALL)
}

fn word(b: &[u8], off: usize) -> u64 {
    u64::from_le_bytes(b[off..off + 8].try_into().unwrap())
}

/// Offset of the image block: T + 8·(11 + 4n).
fn image_offset(b: &[u8]) -> usize {
    (word(b, 56) + 8 * (11 + 4 * word(b, 16))) as usize
}

fn reseal(mut b: Vec<u8>) -> Vec<u8> {
    let end = b.len() - 32;
    let d = Sha256::digest(&b[..end]);
    b[end..].copy_from_slice(&d);
    b
}

/// The sample with the image emptied except for the given (entry, value)s.
fn with_image(entries: &[(usize, u64)]) -> Tally {
    let mut t = sample();
    t.totals.image.iter_mut().for_each(|v| *v = 0);
    for &(i, v) in entries {
        t.totals.image[i] = v;
    }
    t
}

#[test]
fn each_encoding_round_trips_and_the_smallest_is_chosen() {
    let full = sample();
    let n = full.header.layout.n_bins;
    let len = full.totals.image.len();
    assert!(
        full.totals.image.iter().all(|&v| v != 0),
        "the sample fills its image"
    );
    let dense = write_tally_bytes(&full);
    assert_eq!(
        word(&dense, image_offset(&dense)),
        0,
        "a full image stays dense"
    );

    // Two entries: by entries, 2 + 2·2 words instead of 2 + p²n.
    let few = with_image(&[(3, 7), (len - 1, 1 << 40)]);
    let b = write_tally_bytes(&few);
    let off = image_offset(&b);
    assert_eq!((word(&b, off), word(&b, off + 8)), (2, 2));
    assert_eq!(dense.len() - b.len(), 8 * (len - 4));
    assert_eq!(read_tally(&b).unwrap(), few);

    // Two whole pixels: by pixels, 2 + 2·(1 + n) words.
    let px: Vec<(usize, u64)> = (0..n)
        .flat_map(|k| [(n + k, 5 + k as u64), (3 * n + k, 9)])
        .collect();
    let pixels = with_image(&px);
    let b = write_tally_bytes(&pixels);
    let off = image_offset(&b);
    assert_eq!((word(&b, off), word(&b, off + 8)), (1, 2));
    assert_eq!(
        (word(&b, off + 16), word(&b, off + 24)),
        (1, 3),
        "pixel indices"
    );
    assert_eq!(read_tally(&b).unwrap(), pixels);

    // An empty image: the two words of a sparse encoding with m = 0.
    let empty = with_image(&[]);
    let b = write_tally_bytes(&empty);
    assert_eq!(word(&b, image_offset(&b) + 8), 0);
    assert_eq!(dense.len() - b.len(), 8 * len);
    assert_eq!(read_tally(&b).unwrap(), empty);
}

#[test]
fn version_1_files_are_still_read() {
    let t = sample();
    let b = write_tally_bytes(&t);
    let off = image_offset(&b);
    assert_eq!(word(&b, off), 0);
    // Version 1: the same bytes without the two encoding words.
    let mut v1 = b[..off].to_vec();
    v1.extend_from_slice(&b[off + 16..]);
    v1[8..12].copy_from_slice(&1u32.to_le_bytes());
    let v1 = reseal(v1);
    assert_eq!(read_tally(&v1).unwrap(), t);
    // Re-written, it is version 2 with the same content.
    assert_eq!(write_tally_bytes(&read_tally(&v1).unwrap()), b);
}

#[test]
fn bad_sparse_blocks_are_refused() {
    let len = sample().totals.image.len();
    let b = write_tally_bytes(&with_image(&[(3, 7), (10, 8)]));
    let off = image_offset(&b);
    // Indices out of order.
    let mut swapped = b.clone();
    swapped[off + 16..off + 24].copy_from_slice(&10u64.to_le_bytes());
    swapped[off + 24..off + 32].copy_from_slice(&3u64.to_le_bytes());
    let e = read_tally(&reseal(swapped)).unwrap_err();
    assert!(
        matches!(e, TallyFileError::Corrupt(_)) && e.to_string().contains("image block"),
        "{e}"
    );
    // An index beyond the image.
    let mut beyond = b.clone();
    beyond[off + 24..off + 32].copy_from_slice(&(len as u64).to_le_bytes());
    let e = read_tally(&reseal(beyond)).unwrap_err();
    assert!(matches!(e, TallyFileError::Corrupt(_)), "{e}");
    // An unknown encoding, and an entry count the file cannot hold.
    for (pos, v) in [(off, 3u64), (off + 8, u64::MAX), (off + 8, 1_000)] {
        let mut bad = b.clone();
        bad[pos..pos + 8].copy_from_slice(&v.to_le_bytes());
        let e = read_tally(&reseal(bad)).unwrap_err();
        assert!(
            matches!(
                e,
                TallyFileError::Corrupt(_) | TallyFileError::Truncated { .. }
            ),
            "{e}"
        );
    }
}
