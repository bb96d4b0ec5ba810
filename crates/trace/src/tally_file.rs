//! The `.tally` file: a [`Tally`] as bytes, and the atomic writes of tallies
//! and their `<tally>.run.json` sidecars. This is the trace crate's one I/O
//! module (bytes in/out, plus [`write_tally_file`] / [`read_tally_file`] /
//! [`write_run_sidecar`] for paths, the one atomic writer [`write_atomic`]
//! of every stokes output, and the one-writer lock [`TallyLock`]); the
//! runner and the transport do none. A tally is checked on read beyond its
//! checksum: see [`read_tally`].
//!
//! # Format
//!
//! Version 2 (version 1 files are still read: their image block is the
//! dense `p·p·n` values, without the two words of the encoding). All
//! integers are little-endian; "u64 block" means consecutive
//! little-endian `u64` values, "f64 block" consecutive little-endian IEEE-754
//! `f64` values. Let `n` = bins, `p` = pixels, `a` = angle bins, `B` = batch
//! records, `H` = header length.
//!
//! | offset | size | content |
//! |---|---|---|
//! | 0 | 8 | magic `STOKESTL` (ASCII) |
//! | 8 | 4 | format version, u32 (= [`TALLY_FORMAT_VERSION`]) |
//! | 12 | 4 | `H`, u32: length of the postcard header |
//! | 16 | 8 | `n` (u64) |
//! | 24 | 8 | `p` (u64) |
//! | 32 | 8 | `a` (u64) |
//! | 40 | 8 | `B` (u64) |
//! | 48 | 8 | photons done (u64, = totals photons) |
//! | 56 | 8 | `T`, u64: byte offset of the totals block (a multiple of 8) |
//! | 64 | `H` | [`TallyHeader`], postcard 1.x encoding (serde field order) |
//! | 64 + `H` | … | zero padding up to `T` |
//! | `T` | 8 · (11 + 3n + n + I + an) | totals, u64 block (below); `I` = words of the image block |
//! | then | B · 8 · (12 + 4n) | batch records (below), in increasing batch index |
//! | end − 32 | 32 | SHA-256 of every byte before it |
//!
//! Totals block (u64, spectral arrays in fixed point: value = stored / 2^32,
//! see [`crate::tally`]): `photons`; `buckets[7]` in [`crate::tally::Bucket`]
//! order (exit.top, exit.side, exit.bottom, absorbed.die, absorbed.substrate,
//! absorbed.medium, truncated); `events[3]` (scatter, fluoresce, interface);
//! `face_spectra` top, side, bottom (`n` each); `center_spectrum` (`n`);
//! the image block (the `p·p·n` image, index `(iy·p + ix)·n + k`, in one
//! of three encodings, whichever is smallest, dense on a tie); `angular`
//! (`a·n`, index `θbin·n + k`).
//!
//! Image block: u64 `encoding`, u64 `m`, then
//! - encoding 0, dense: the `m = p·p·n` values;
//! - encoding 1, pixels: `m` pixel indices `iy·p + ix` (strictly
//!   increasing), then the `m·n` values of those pixels (the other pixels
//!   are zero);
//! - encoding 2, entries: `m` entry indices `(iy·p + ix)·n + k` (strictly
//!   increasing), then their `m` values (the other entries are zero).
//!
//! So `I` = 2 + `p·p·n`, 2 + `m·(1 + n)` or 2 + `2m`. A short run leaves
//! most of the image zero: entries then take a fraction of the dense size.
//!
//! One batch record: u64 `batch_index`, u64 `photons`, u64 `buckets[7]`,
//! u64 `events[3]`, then f64 `face_spectra` top, side, bottom (`n` each) and
//! f64 `center_spectrum` (`n`) — photon numbers of that batch alone, for
//! standard errors by batch means.
//!
//! A tally holds no wall-clock time, host or thread count, so the same seed,
//! photon count and batch size give the same bytes however the run was split;
//! those live in the sidecar `<tally>.run.json` ([`RunInfo`]).
//!
//! Reading the image with numpy:
//!
//! ```python
//! import numpy as np
//! raw = open("scene.tally", "rb").read()
//! assert raw[:8] == b"STOKESTL"
//! version = int(np.frombuffer(raw, "<u4", count=1, offset=8)[0])
//! n, p, a, nb, photons, T = (int(v) for v in np.frombuffer(raw, "<u8", count=6, offset=16))
//! off = T + 8 * (11 + 4 * n)
//! flat = np.zeros(p * p * n, "<u8")
//! if version == 1:
//!     enc, m, body = 0, p * p * n, off
//! else:
//!     enc, m = (int(v) for v in np.frombuffer(raw, "<u8", count=2, offset=off))
//!     body = off + 16
//! if enc == 0:
//!     flat[:] = np.frombuffer(raw, "<u8", count=m, offset=body)
//! else:
//!     idx = np.frombuffer(raw, "<u8", count=m, offset=body)
//!     vals = np.frombuffer(raw, "<u8", count=m * n if enc == 1 else m, offset=body + 8 * m)
//!     if enc == 1:
//!         flat.reshape(p * p, n)[idx] = vals.reshape(m, n)
//!     else:
//!         flat[idx] = vals
//! image = flat.reshape(p, p, n) / 2.0**32 / photons   # [iy, ix, k], per launched photon
//! ```

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::tally::{BatchSummary, Tally, TallyHeader, TallyTotals, N_BUCKETS, N_EVENTS};

/// The 8 bytes every tally file starts with.
pub const TALLY_MAGIC: &[u8; 8] = b"STOKESTL";
/// The format version this build writes and reads.
pub const TALLY_FORMAT_VERSION: u32 = 2;
/// Bytes before the postcard header.
pub const PREAMBLE_LEN: usize = 64;
const CHECKSUM_LEN: usize = 32;

/// Why a tally could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum TallyFileError {
    #[error("not a stokes tally file (it does not start with `STOKESTL`, found {found:?}): check the file name")]
    Foreign { found: String },
    #[error(
        "tally format version {found}, but this stokes reads version {supported} and older: \
         regenerate it with `stokes trace` of this build (or read it with the stokes version that wrote it)"
    )]
    UnsupportedVersion { found: u32, supported: u32 },
    #[error(
        "truncated tally: {found} bytes, its own header promises {expected}: the file was cut short; \
         delete it and re-run `stokes trace`"
    )]
    Truncated { found: u64, expected: u64 },
    #[error("damaged tally: {0}; delete it and re-run `stokes trace`")]
    Corrupt(String),
    /// An I/O error on `path` (the cause is in the message, not a `source`).
    #[error("{}: {error}", path.display())]
    Io { path: PathBuf, error: std::io::Error },
    /// Another process writes the tally.
    #[error(
        "{} is being written by {holder} (it holds the lock {}): two runs on one tally would lose one's photons; \
         wait for it to finish, or give each run its own -o (e.g. one file per --shard, then `stokes merge`)",
        tally.display(),
        lock.display()
    )]
    Locked { tally: PathBuf, holder: String, lock: PathBuf },
    /// A format error in the file at `path`.
    #[error("{}: {error}", path.display())]
    File { path: PathBuf, error: Box<TallyFileError> },
}

fn put_u64(out: &mut Vec<u8>, v: u64) {
    out.extend_from_slice(&v.to_le_bytes());
}

fn put_f64(out: &mut Vec<u8>, v: f64) {
    out.extend_from_slice(&v.to_le_bytes());
}

/// Number of u64 words of the totals block, given the image block's.
fn totals_words(n: u64, image_words: u64, a: u64) -> Option<u64> {
    let ang = a.checked_mul(n)?;
    (1 + N_BUCKETS as u64 + N_EVENTS as u64).checked_add(n.checked_mul(4)?)?.checked_add(image_words)?.checked_add(ang)
}

/// Image block encodings (see `# Format`).
const IMAGE_DENSE: u64 = 0;
const IMAGE_PIXELS: u64 = 1;
const IMAGE_ENTRIES: u64 = 2;

/// The smallest encoding of the image: (encoding, m, block words).
fn image_encoding(image: &[u64], n: usize) -> (u64, u64, u64) {
    let len = image.len() as u64;
    let entries = image.iter().filter(|&&v| v != 0).count() as u64;
    let pixels = if n == 0 { 0 } else { image.chunks(n).filter(|px| px.iter().any(|&v| v != 0)).count() as u64 };
    let mut best = (IMAGE_DENSE, len, 2 + len);
    for cand in [(IMAGE_PIXELS, pixels, 2 + pixels * (1 + n as u64)), (IMAGE_ENTRIES, entries, 2 + 2 * entries)] {
        if cand.2 < best.2 {
            best = cand;
        }
    }
    best
}

/// Writes the image block (see `# Format`).
fn put_image(out: &mut Vec<u8>, image: &[u64], n: usize) {
    let (enc, m, _) = image_encoding(image, n);
    put_u64(out, enc);
    put_u64(out, m);
    match enc {
        IMAGE_PIXELS => {
            let hit = |px: &[u64]| px.iter().any(|&v| v != 0);
            for (i, px) in image.chunks(n).enumerate() {
                if hit(px) {
                    put_u64(out, i as u64);
                }
            }
            for px in image.chunks(n).filter(|px| hit(px)) {
                px.iter().for_each(|&v| put_u64(out, v));
            }
        }
        IMAGE_ENTRIES => {
            for (i, _) in image.iter().enumerate().filter(|(_, &v)| v != 0) {
                put_u64(out, i as u64);
            }
            image.iter().filter(|&&v| v != 0).for_each(|&v| put_u64(out, v));
        }
        _ => image.iter().for_each(|&v| put_u64(out, v)),
    }
}

/// Words of the image block whose first two words (version 2) are
/// `enc`, `m`; None when they are not a valid encoding for the layout.
fn image_block_words(enc: u64, m: u64, n: u64, p: u64) -> Option<u64> {
    let pixels = p.checked_mul(p)?;
    let len = pixels.checked_mul(n)?;
    match enc {
        IMAGE_DENSE if m == len => len.checked_add(2),
        IMAGE_PIXELS if m <= pixels => m.checked_mul(n.checked_add(1)?)?.checked_add(2),
        IMAGE_ENTRIES if m <= len => m.checked_mul(2)?.checked_add(2),
        _ => None,
    }
}

/// Number of 8-byte words of one batch record.
fn batch_words(n: u64) -> Option<u64> {
    n.checked_mul(4)?.checked_add(2 + N_BUCKETS as u64 + N_EVENTS as u64)
}

/// Encodes a tally (see the module's `# Format`). Batches are written in
/// increasing batch index whatever their order in `tally.batches`.
pub fn write_tally_bytes(tally: &Tally) -> Vec<u8> {
    let layout = &tally.header.layout;
    let (n, p, a) = (layout.n_bins as u64, layout.pixels as u64, layout.angle_bins as u64);
    let header = postcard::to_allocvec(&tally.header).expect("postcard encodes a TallyHeader");
    let totals_offset = (PREAMBLE_LEN + header.len()).div_ceil(8) * 8;
    let t = &tally.totals;
    let image_words = image_encoding(&t.image, n as usize).2;
    let words = totals_words(n, image_words, a).expect("tally size fits u64") as usize;
    let bw = batch_words(n).expect("batch size fits u64") as usize;
    let mut out = Vec::with_capacity(totals_offset + 8 * (words + bw * tally.batches.len()) + CHECKSUM_LEN);
    out.extend_from_slice(TALLY_MAGIC);
    out.extend_from_slice(&TALLY_FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(header.len() as u32).to_le_bytes());
    for v in [n, p, a, tally.batches.len() as u64, t.photons, totals_offset as u64] {
        put_u64(&mut out, v);
    }
    out.extend_from_slice(&header);
    out.resize(totals_offset, 0);

    put_u64(&mut out, t.photons);
    for &v in t.buckets.iter().chain(&t.events) {
        put_u64(&mut out, v);
    }
    for arr in t.face_spectra.iter().chain([&t.center_spectrum]) {
        for &v in arr {
            put_u64(&mut out, v);
        }
    }
    put_image(&mut out, &t.image, n as usize);
    for &v in &t.angular {
        put_u64(&mut out, v);
    }

    let mut order: Vec<&BatchSummary> = tally.batches.iter().collect();
    order.sort_by_key(|b| b.batch_index);
    for b in order {
        put_u64(&mut out, b.batch_index);
        put_u64(&mut out, b.photons);
        for &v in b.buckets.iter().chain(&b.events) {
            put_u64(&mut out, v);
        }
        for arr in b.face_spectra.iter().chain([&b.center_spectrum]) {
            for &v in arr {
                put_f64(&mut out, v);
            }
        }
    }
    let digest = Sha256::digest(&out);
    out.extend_from_slice(&digest);
    out
}

/// A little-endian cursor over a checked byte range.
struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl Reader<'_> {
    fn u64(&mut self) -> u64 {
        let v = u64::from_le_bytes(self.bytes[self.pos..self.pos + 8].try_into().unwrap());
        self.pos += 8;
        v
    }
    fn f64(&mut self) -> f64 {
        f64::from_bits(self.u64())
    }
    fn u64s(&mut self, n: usize) -> Vec<u64> {
        (0..n).map(|_| self.u64()).collect()
    }
    fn f64s(&mut self, n: usize) -> Vec<f64> {
        (0..n).map(|_| self.f64()).collect()
    }
    fn array<const N: usize>(&mut self) -> [u64; N] {
        std::array::from_fn(|_| self.u64())
    }
}

/// Decodes and checks a tally file's bytes: magic, version, length,
/// checksum, header, and its content (a non-empty layout, finite values,
/// batch indices in range, buckets that sum to the photons, batch records
/// that add up to the totals).
pub fn read_tally(bytes: &[u8]) -> Result<Tally, TallyFileError> {
    if bytes.len() < TALLY_MAGIC.len() || &bytes[..8] != TALLY_MAGIC {
        let head = &bytes[..bytes.len().min(8)];
        if TALLY_MAGIC.starts_with(head) && !head.is_empty() {
            return Err(TallyFileError::Truncated {
                found: bytes.len() as u64,
                expected: (PREAMBLE_LEN + CHECKSUM_LEN) as u64,
            });
        }
        return Err(TallyFileError::Foreign { found: String::from_utf8_lossy(head).into_owned() });
    }
    if bytes.len() < 12 {
        return Err(TallyFileError::Truncated {
            found: bytes.len() as u64,
            expected: (PREAMBLE_LEN + CHECKSUM_LEN) as u64,
        });
    }
    let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
    if version == 0 || version > TALLY_FORMAT_VERSION {
        return Err(TallyFileError::UnsupportedVersion { found: version, supported: TALLY_FORMAT_VERSION });
    }
    if bytes.len() < PREAMBLE_LEN + CHECKSUM_LEN {
        return Err(TallyFileError::Truncated {
            found: bytes.len() as u64,
            expected: (PREAMBLE_LEN + CHECKSUM_LEN) as u64,
        });
    }
    let header_len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as u64;
    let mut pre = Reader { bytes, pos: 16 };
    let [n, p, a, nb, photons, totals_offset] = pre.array::<6>();
    let bad_size = || TallyFileError::Corrupt("the size fields of the preamble are inconsistent".into());
    if totals_offset % 8 != 0 || totals_offset < PREAMBLE_LEN as u64 + header_len {
        return Err(bad_size());
    }
    // The image block's size: dense in version 1; from its first two words
    // (encoding, m) in version 2.
    let image_at = (|| totals_offset.checked_add(n.checked_mul(4)?.checked_add(11)?.checked_mul(8)?))().ok_or_else(bad_size)?;
    let (image_enc, image_m, image_words) = if version == 1 {
        let len = p.checked_mul(p).and_then(|v| v.checked_mul(n)).ok_or_else(bad_size)?;
        (IMAGE_DENSE, len, len)
    } else {
        let need = image_at.checked_add(16 + CHECKSUM_LEN as u64).ok_or_else(bad_size)?;
        if (bytes.len() as u64) < need {
            return Err(TallyFileError::Truncated { found: bytes.len() as u64, expected: need });
        }
        let mut w = Reader { bytes, pos: image_at as usize };
        let (enc, m) = (w.u64(), w.u64());
        let words = image_block_words(enc, m, n, p).ok_or_else(|| {
            TallyFileError::Corrupt(format!("image block: encoding {enc} with {m} entries does not fit the layout"))
        })?;
        (enc, m, words)
    };
    let expected = (|| {
        let body = totals_words(n, image_words, a)?.checked_add(batch_words(n)?.checked_mul(nb)?)?.checked_mul(8)?;
        totals_offset.checked_add(body)?.checked_add(CHECKSUM_LEN as u64)
    })()
    .ok_or_else(bad_size)?;
    if (bytes.len() as u64) < expected {
        return Err(TallyFileError::Truncated { found: bytes.len() as u64, expected });
    }
    if bytes.len() as u64 > expected {
        return Err(TallyFileError::Corrupt(format!(
            "{} bytes where its header promises {expected} (trailing data)",
            bytes.len()
        )));
    }
    let body_end = bytes.len() - CHECKSUM_LEN;
    if Sha256::digest(&bytes[..body_end]).as_slice() != &bytes[body_end..] {
        return Err(TallyFileError::Corrupt("SHA-256 checksum mismatch (a byte changed since it was written)".into()));
    }
    let header: TallyHeader = postcard::from_bytes(&bytes[PREAMBLE_LEN..PREAMBLE_LEN + header_len as usize])
        .map_err(|e| TallyFileError::Corrupt(format!("header does not decode ({e})")))?;
    let l = &header.layout;
    if (l.n_bins as u64, l.pixels as u64, l.angle_bins as u64) != (n, p, a) || header.grid_nm.len() as u64 != n {
        return Err(TallyFileError::Corrupt("the header's layout disagrees with the preamble".into()));
    }
    let (n, p, a) = (n as usize, p as usize, a as usize);
    let mut r = Reader { bytes, pos: totals_offset as usize };
    let totals = TallyTotals {
        photons: r.u64(),
        buckets: r.array::<N_BUCKETS>(),
        events: r.array::<N_EVENTS>(),
        face_spectra: [r.u64s(n), r.u64s(n), r.u64s(n)],
        center_spectrum: r.u64s(n),
        image: read_image(&mut r, version, image_enc, image_m as usize, p * p, n)?,
        angular: r.u64s(a * n),
    };
    let mut batches = Vec::with_capacity(nb as usize);
    for _ in 0..nb {
        batches.push(BatchSummary {
            batch_index: r.u64(),
            photons: r.u64(),
            buckets: r.array::<N_BUCKETS>(),
            events: r.array::<N_EVENTS>(),
            face_spectra: [r.f64s(n), r.f64s(n), r.f64s(n)],
            center_spectrum: r.f64s(n),
        });
    }
    debug_assert_eq!(r.pos, body_end);
    let tally = Tally { header, totals, batches };
    check_consistent(&tally, photons)?;
    Ok(tally)
}

/// Decodes the image block at the reader (its size was checked).
fn read_image(r: &mut Reader, version: u32, enc: u64, m: usize, pixels: usize, n: usize) -> Result<Vec<u64>, TallyFileError> {
    if version >= 2 {
        r.pos += 16;
    }
    let bad = |what: &str| TallyFileError::Corrupt(format!("image block: {what}"));
    match enc {
        IMAGE_DENSE => Ok(r.u64s(m)),
        IMAGE_PIXELS | IMAGE_ENTRIES => {
            let (limit, width) = if enc == IMAGE_PIXELS { (pixels, n) } else { (pixels * n, 1) };
            let idx = r.u64s(m);
            if idx.windows(2).any(|w| w[0] >= w[1]) || idx.last().is_some_and(|&i| i as usize >= limit) {
                return Err(bad("indices are not strictly increasing inside the image"));
            }
            let mut image = vec![0u64; pixels * n];
            for &i in &idx {
                let at = i as usize * width;
                for v in &mut image[at..at + width] {
                    *v = r.u64();
                }
            }
            Ok(image)
        }
        _ => Err(bad("unknown encoding")),
    }
}

/// The tally's content must make sense even when its checksum is valid
/// (a buggy or hostile writer can checksum anything): a non-empty layout,
/// finite header values, batch records in strictly increasing order with
/// indices a run can have, each holding 1 … batch_photons photons that all
/// ended in one bucket, finite non-negative values, and the records adding
/// up to the totals' photons, buckets and events.
fn check_consistent(t: &Tally, preamble_photons: u64) -> Result<(), TallyFileError> {
    let bad = |what: String| Err(TallyFileError::Corrupt(what));
    let h = &t.header;
    let l = &h.layout;
    if l.n_bins == 0 || l.pixels == 0 || l.angle_bins == 0 {
        return bad(format!(
            "its layout is empty ({} bins, {} pixels, {} angle bins; each must be ≥ 1)",
            l.n_bins, l.pixels, l.angle_bins
        ));
    }
    if h.batch_photons == 0 {
        return bad("its header says 0 photons per batch".into());
    }
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    if !(finite(&h.grid_nm)
        && finite(&h.source_photon_pdf)
        && finite(&l.central_zone_mm)
        && finite(&l.image_half_extent_mm)
        && h.power_in_w.is_finite()
        && h.volume_fraction.is_none_or(f64::is_finite))
    {
        return bad("its header holds a value that is not a finite number".into());
    }
    if t.totals.photons != preamble_photons {
        return bad("photons in the preamble and the totals differ".into());
    }
    if t.totals.photons > crate::runner::MAX_PHOTONS {
        return bad(format!("{} photons, more than a tally can hold ({})", t.totals.photons, crate::runner::MAX_PHOTONS));
    }
    if t.totals.buckets.iter().fold(0u64, |s, &v| s.saturating_add(v)) != t.totals.photons {
        return bad("its buckets do not add up to its photon count".into());
    }
    if t.batches.windows(2).any(|w| w[0].batch_index >= w[1].batch_index) {
        return bad("batch records are not in strictly increasing batch order".into());
    }
    let max_batches = crate::runner::n_batches(crate::runner::MAX_PHOTONS, h.batch_photons);
    let mut photons = 0u64;
    let mut buckets = [0u64; N_BUCKETS];
    let mut events = [0u64; N_EVENTS];
    for b in &t.batches {
        if b.batch_index >= max_batches {
            return bad(format!(
                "batch index {} is out of range (a run of batches of {} photons has fewer than {max_batches})",
                b.batch_index, h.batch_photons
            ));
        }
        if b.photons == 0 || b.photons > h.batch_photons {
            return bad(format!("batch {} holds {} photons (batches hold 1 … {})", b.batch_index, b.photons, h.batch_photons));
        }
        if b.buckets.iter().sum::<u64>() != b.photons {
            return bad(format!("the buckets of batch {} do not add up to its photons", b.batch_index));
        }
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        if b.face_spectra.iter().chain([&b.center_spectrum]).flatten().any(|x| !(x.is_finite() && *x >= 0.0)) {
            return bad(format!("batch {} holds a value that is negative or not a finite number", b.batch_index));
        }
        photons = photons.wrapping_add(b.photons);
        for (sum, v) in buckets.iter_mut().zip(b.buckets) {
            *sum = sum.wrapping_add(v);
        }
        for (sum, v) in events.iter_mut().zip(b.events) {
            *sum = sum.wrapping_add(v);
        }
    }
    if photons != t.totals.photons || buckets != t.totals.buckets || events != t.totals.events {
        return bad("the batch records do not add up to the totals".into());
    }
    Ok(())
}

fn in_file(path: &Path, e: TallyFileError) -> TallyFileError {
    match e {
        e @ (TallyFileError::Io { .. } | TallyFileError::File { .. }) => e,
        e => TallyFileError::File { path: path.to_path_buf(), error: Box::new(e) },
    }
}

/// Reads and checks a tally file; errors name the file.
pub fn read_tally_file(path: &Path) -> Result<Tally, TallyFileError> {
    let bytes = std::fs::read(path).map_err(|error| TallyFileError::Io { path: path.to_path_buf(), error })?;
    read_tally(&bytes).map_err(|e| in_file(path, e))
}

/// Temporary files of [`write_atomic`] are named `.stokes-<random>.tmp`
/// in the target directory (short, so that any final name the file system
/// accepts works).
pub const TEMP_PREFIX: &str = ".stokes-";
const TEMP_SUFFIX: &str = ".tmp";
/// A temporary file older than this, that no live writer holds locked, is
/// the leftover of a killed run and is removed by the next write into its
/// directory.
const STALE_TEMP_AGE: std::time::Duration = std::time::Duration::from_secs(60);
/// The longest file name (bytes) of common Linux file systems.
const NAME_MAX: usize = 255;

fn dir_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// A file written in full to a temporary file next to its final path,
/// fsynced, and not yet renamed: [`StagedFile::commit`] renames it into
/// place; dropping it removes the temporary file.
#[derive(Debug)]
pub struct StagedFile {
    tmp: tempfile::NamedTempFile,
    path: PathBuf,
}

impl StagedFile {
    /// The final path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Renames the temporary file over the final path and fsyncs the
    /// directory.
    pub fn commit(self) -> Result<(), TallyFileError> {
        let path = self.path;
        let io = |error| TallyFileError::Io { path: path.clone(), error };
        self.tmp.persist(&path).map_err(|e| io(e.error))?;
        if let Ok(d) = std::fs::File::open(dir_of(&path)) {
            let _ = d.sync_all();
        }
        Ok(())
    }
}

/// Writes `bytes` to a new temporary file beside `path` (see [`StagedFile`]):
/// a random name created exclusively (`O_CREAT | O_EXCL`, so a planted file
/// or symlink is never followed or reused), locked while it is written,
/// with the permissions of a new file (0666 less the umask), fsynced.
/// Stale temporary files of killed runs in that directory are removed.
pub fn stage_file(path: &Path, bytes: &[u8]) -> Result<StagedFile, TallyFileError> {
    let io = |error| TallyFileError::Io { path: path.to_path_buf(), error };
    if path.file_name().is_none() {
        return Err(io(std::io::Error::new(std::io::ErrorKind::InvalidInput, "not a file name")));
    }
    let dir = dir_of(path);
    remove_stale_temps(&dir);
    let mut tmp = new_temp_in(&dir).map_err(io)?;
    let written = (|| {
        let _ = tmp.as_file().try_lock();
        tmp.write_all(bytes)?;
        tmp.as_file().sync_all()
    })();
    written.map_err(io)?;
    Ok(StagedFile { tmp, path: path.to_path_buf() })
}

fn new_temp_in(dir: &Path) -> std::io::Result<tempfile::NamedTempFile> {
    let mut b = tempfile::Builder::new();
    b.prefix(TEMP_PREFIX).suffix(TEMP_SUFFIX).rand_bytes(12);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        b.permissions(std::fs::Permissions::from_mode(0o666));
    }
    b.tempfile_in(dir)
}

/// Checks that a file can be created in the directory of `path` (creates
/// and removes a temporary file): run before a long computation, so that a
/// read-only or missing directory fails at once, not at the first save.
pub fn check_writable(path: &Path) -> Result<(), TallyFileError> {
    let dir = dir_of(path);
    new_temp_in(&dir).map(drop).map_err(|error| TallyFileError::Io { path: path.to_path_buf(), error })
}

/// Removes `TEMP_PREFIX…TEMP_SUFFIX` regular files in `dir` older than
/// [`STALE_TEMP_AGE`] that no process holds locked. Best effort.
fn remove_stale_temps(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        let name = e.file_name();
        let name = name.to_string_lossy();
        if !(name.starts_with(TEMP_PREFIX) && name.ends_with(TEMP_SUFFIX)) {
            continue;
        }
        let Ok(meta) = std::fs::symlink_metadata(e.path()) else { continue };
        let old = meta.modified().ok().and_then(|m| m.elapsed().ok()).is_some_and(|age| age > STALE_TEMP_AGE);
        if !meta.file_type().is_file() || !old {
            continue;
        }
        if let Ok(f) = std::fs::File::open(e.path()) {
            if f.try_lock().is_ok() {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

/// Writes `bytes` to `path` atomically: [`stage_file`], then rename over
/// `path` and fsync of the directory. A reader (or `make`) sees either the
/// old file or the whole new one, never a part; on error the temporary
/// file is removed. This is the one writer of every stokes output.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), TallyFileError> {
    stage_file(path, bytes)?.commit()
}

/// Writes a set of files all or nothing: every file is staged (written in
/// full, fsynced) before the first is renamed into place, in the given
/// order. An error while staging leaves every old file as it was and no
/// new one.
pub fn write_atomic_set(files: &[(PathBuf, Vec<u8>)]) -> Result<(), TallyFileError> {
    let staged = files.iter().map(|(p, b)| stage_file(p, b)).collect::<Result<Vec<_>, _>>()?;
    for s in staged {
        s.commit()?;
    }
    Ok(())
}

/// `<path><suffix>` (e.g. `scene.tally.run.json`); when that name would be
/// longer than the file system allows, the name is shortened and made
/// unique with a hash of the full name, so every name `path` can have
/// has a companion.
pub fn companion_path(path: &Path, suffix: &str) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let full = format!("{name}{suffix}");
    if full.len() <= NAME_MAX {
        let mut s = path.as_os_str().to_owned();
        s.push(suffix);
        return PathBuf::from(s);
    }
    let hash: String = Sha256::digest(name.as_bytes())[..8].iter().map(|b| format!("{b:02x}")).collect();
    let mut keep = NAME_MAX - suffix.len() - hash.len() - 1;
    while !name.is_char_boundary(keep) {
        keep -= 1;
    }
    dir_of(path).join(format!("{}~{hash}{suffix}", &name[..keep]))
}

/// An exclusive advisory lock (`flock`) on `<tally>.lock`, held by the one
/// writer of a tally for its whole run; the lock file names the holder
/// (pid and host) and is removed on drop. A killed holder's lock is
/// released by the kernel.
#[derive(Debug)]
pub struct TallyLock {
    file: std::fs::File,
    path: PathBuf,
}

/// `<tally>.lock`.
pub fn lock_path(tally_path: &Path) -> PathBuf {
    companion_path(tally_path, ".lock")
}

impl TallyLock {
    /// Takes the lock of `tally_path` without waiting; `holder` (e.g.
    /// `pid 123 on host`) is written into the lock file. Fails with
    /// [`TallyFileError::Locked`] naming the current holder.
    pub fn acquire(tally_path: &Path, holder: &str) -> Result<TallyLock, TallyFileError> {
        let path = lock_path(tally_path);
        let io = |error| TallyFileError::Io { path: path.clone(), error };
        loop {
            let mut file = std::fs::OpenOptions::new().read(true).write(true).create(true).truncate(false).open(&path).map_err(io)?;
            match file.try_lock() {
                Ok(()) => {}
                Err(std::fs::TryLockError::WouldBlock) => {
                    let mut held = String::new();
                    let _ = std::io::Read::read_to_string(&mut file, &mut held);
                    let held = held.trim();
                    return Err(TallyFileError::Locked {
                        tally: tally_path.to_path_buf(),
                        holder: if held.is_empty() { "another stokes process".into() } else { held.to_string() },
                        lock: path,
                    });
                }
                Err(std::fs::TryLockError::Error(e)) => return Err(io(e)),
            }
            // The previous holder may have removed the file between our
            // open and lock: retry unless we hold the file at the path.
            #[cfg(unix)]
            {
                use std::os::unix::fs::MetadataExt;
                let ours = file.metadata().map_err(io)?;
                match std::fs::metadata(&path) {
                    Ok(m) if m.ino() == ours.ino() && m.dev() == ours.dev() => {}
                    _ => continue,
                }
            }
            file.set_len(0).map_err(io)?;
            file.write_all(format!("{holder}\n").as_bytes()).map_err(io)?;
            return Ok(TallyLock { file, path });
        }
    }
}

impl Drop for TallyLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
        let _ = self.file.unlock();
    }
}

/// Encodes a tally and writes it atomically to `path`.
pub fn write_tally_file(path: &Path, tally: &Tally) -> Result<(), TallyFileError> {
    write_atomic(path, &write_tally_bytes(tally))
}

/// What a `trace` invocation cost — kept out of the tally so the tally stays
/// reproducible. Written as `<tally>.run.json` (e.g. `scene.tally.run.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// Wall-clock seconds of all the invocations that built the tally (the
    /// sum over resumed runs; for a merged tally, the sum over its shards).
    pub elapsed_s: f64,
    /// Wall-clock seconds of the last invocation.
    pub elapsed_s_last_run: f64,
    /// Photons traced by the last invocation.
    pub photons_last_run: u64,
    /// photons_last_run / elapsed_s_last_run.
    pub photons_per_s: f64,
    /// Photons in the tally.
    pub photons_total: u64,
    /// Worker threads of the last invocation.
    pub threads: usize,
    pub host: String,
    /// `stokes` version of the last invocation.
    pub producer: String,
}

/// `<tally>.run.json`: the tally's full file name with `.run.json` appended.
pub fn sidecar_path(tally_path: &Path) -> PathBuf {
    companion_path(tally_path, ".run.json")
}

/// Writes the sidecar of `tally_path` atomically.
pub fn write_run_sidecar(tally_path: &Path, info: &RunInfo) -> Result<(), TallyFileError> {
    let mut text = serde_json::to_string_pretty(info).expect("RunInfo serialises");
    text.push('\n');
    write_atomic(&sidecar_path(tally_path), text.as_bytes())
}

/// Reads the sidecar of `tally_path`, None when absent or unreadable.
pub fn read_run_sidecar(tally_path: &Path) -> Option<RunInfo> {
    let text = std::fs::read_to_string(sidecar_path(tally_path)).ok()?;
    serde_json::from_str(&text).ok()
}
