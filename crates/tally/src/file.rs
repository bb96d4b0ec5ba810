//! The `.tally` file: a [`Tally`] as bytes ([`write_tally_bytes`],
//! [`read_tally`]) and as a file ([`write_tally_file`], atomically through
//! [`write_atomic`]; [`read_tally_file`]). A tally is checked on read beyond
//! its checksum: see [`read_tally`].
//!
//! # Format
//!
//! Version 2, or version 3 when the tally has optional sections (a
//! far-field, reweighted tallies: [`crate::section`]), which are then
//! written after the batch records; a tally without any is written as
//! version 2, byte for byte. Version 1 files are still read: their image
//! block is the dense `p·p·n` values, without the two words of the
//! encoding. All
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
//! | then | … | version 3 only: the sections ([`crate::section`]'s `# Format`) |
//! | end − 32 | 32 | SHA-256 of every byte before it |
//!
//! Totals block (u64, spectral arrays in fixed point: value = stored / 2^32,
//! see [`crate::total`]): `photons`; `buckets[7]` in [`crate::Bucket::ALL`]
//! order (exit.top, exit.side, exit.bottom, absorbed.die, absorbed.substrate,
//! absorbed.medium, truncated; a reflector cup's `absorbed.reflector` is the
//! `REFLECTR` section, [`crate::reflector`]); `events[3]` (scatter, fluoresce, interface);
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
//! those live in the sidecar `<tally>.run.json` ([`crate::RunInfo`]).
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

use std::path::Path;

use sha2::{Digest, Sha256};

use crate::atomic::write_atomic;
use crate::batch::{N_BUCKETS, N_EVENTS};
use crate::error::TallyFileError;
use crate::section::{tag_text, Sections};
use crate::total::{n_batches, BatchSummary, Tally, TallyHeader, TallyTotals, MAX_PHOTONS};

/// The 8 bytes every tally file starts with.
pub const TALLY_MAGIC: &[u8; 8] = b"STOKESTL";
/// The newest format version this build writes and reads.
pub const TALLY_FORMAT_VERSION: u32 = 3;
/// The version written when a tally has no optional section.
const VERSION_WITHOUT_SECTIONS: u32 = 2;
/// Bytes before the postcard header.
pub const PREAMBLE_LEN: usize = 64;
const CHECKSUM_LEN: usize = 32;

fn put_u64(out: &mut Vec<u8>, v: u64) {
    out.extend_from_slice(&v.to_le_bytes());
}

fn put_f64(out: &mut Vec<u8>, v: f64) {
    out.extend_from_slice(&v.to_le_bytes());
}

/// Number of u64 words of the totals block, given the image block's.
fn totals_words(n: u64, image_words: u64, a: u64) -> Option<u64> {
    let ang = a.checked_mul(n)?;
    (1 + N_BUCKETS as u64 + N_EVENTS as u64)
        .checked_add(n.checked_mul(4)?)?
        .checked_add(image_words)?
        .checked_add(ang)
}

/// Image block encodings (see `# Format`).
const IMAGE_DENSE: u64 = 0;
const IMAGE_PIXELS: u64 = 1;
const IMAGE_ENTRIES: u64 = 2;

/// The smallest encoding of the image: (encoding, m, block words).
fn image_encoding(image: &[u64], n: usize) -> (u64, u64, u64) {
    let len = image.len() as u64;
    let entries = image.iter().filter(|&&v| v != 0).count() as u64;
    let pixels = if n == 0 {
        0
    } else {
        image
            .chunks(n)
            .filter(|px| px.iter().any(|&v| v != 0))
            .count() as u64
    };
    let mut best = (IMAGE_DENSE, len, 2 + len);
    for cand in [
        (IMAGE_PIXELS, pixels, 2 + pixels * (1 + n as u64)),
        (IMAGE_ENTRIES, entries, 2 + 2 * entries),
    ] {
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
            image
                .iter()
                .filter(|&&v| v != 0)
                .for_each(|&v| put_u64(out, v));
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
    n.checked_mul(4)?
        .checked_add(2 + N_BUCKETS as u64 + N_EVENTS as u64)
}

/// Encodes a tally (see the module's `# Format`). Batches are written in
/// increasing batch index whatever their order in `tally.batches`.
pub fn write_tally_bytes(tally: &Tally) -> Vec<u8> {
    let layout = &tally.header.layout;
    let (n, p, a) = (
        layout.n_bins as u64,
        layout.pixels as u64,
        layout.angle_bins as u64,
    );
    let header = postcard::to_allocvec(&tally.header).expect("postcard encodes a TallyHeader");
    let totals_offset = (PREAMBLE_LEN + header.len()).div_ceil(8) * 8;
    let t = &tally.totals;
    let image_words = image_encoding(&t.image, n as usize).2;
    let words = totals_words(n, image_words, a).expect("tally size fits u64") as usize;
    let bw = batch_words(n).expect("batch size fits u64") as usize;
    let mut out =
        Vec::with_capacity(totals_offset + 8 * (words + bw * tally.batches.len()) + CHECKSUM_LEN);
    let version = if tally.sections.is_empty() {
        VERSION_WITHOUT_SECTIONS
    } else {
        TALLY_FORMAT_VERSION
    };
    out.extend_from_slice(TALLY_MAGIC);
    out.extend_from_slice(&version.to_le_bytes());
    out.extend_from_slice(&(header.len() as u32).to_le_bytes());
    for v in [
        n,
        p,
        a,
        tally.batches.len() as u64,
        t.photons,
        totals_offset as u64,
    ] {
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
    if version >= 3 {
        let count_at = out.len();
        put_u64(&mut out, 0);
        let count = tally.sections.encode(&mut out);
        out[count_at..count_at + 8].copy_from_slice(&count.to_le_bytes());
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
        return Err(TallyFileError::Foreign {
            found: String::from_utf8_lossy(head).into_owned(),
        });
    }
    if bytes.len() < 12 {
        return Err(TallyFileError::Truncated {
            found: bytes.len() as u64,
            expected: (PREAMBLE_LEN + CHECKSUM_LEN) as u64,
        });
    }
    let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
    if version == 0 || version > TALLY_FORMAT_VERSION {
        return Err(TallyFileError::UnsupportedVersion {
            found: version,
            supported: TALLY_FORMAT_VERSION,
        });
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
    let bad_size =
        || TallyFileError::Corrupt("the size fields of the preamble are inconsistent".into());
    if totals_offset % 8 != 0 || totals_offset < PREAMBLE_LEN as u64 + header_len {
        return Err(bad_size());
    }
    // The image block's size: dense in version 1; from its first two words
    // (encoding, m) in version 2.
    let image_at =
        (|| totals_offset.checked_add(n.checked_mul(4)?.checked_add(11)?.checked_mul(8)?))()
            .ok_or_else(bad_size)?;
    let (image_enc, image_m, image_words) = if version == 1 {
        let len = p
            .checked_mul(p)
            .and_then(|v| v.checked_mul(n))
            .ok_or_else(bad_size)?;
        (IMAGE_DENSE, len, len)
    } else {
        let need = image_at
            .checked_add(16 + CHECKSUM_LEN as u64)
            .ok_or_else(bad_size)?;
        if (bytes.len() as u64) < need {
            return Err(TallyFileError::Truncated {
                found: bytes.len() as u64,
                expected: need,
            });
        }
        let mut w = Reader {
            bytes,
            pos: image_at as usize,
        };
        let (enc, m) = (w.u64(), w.u64());
        let words = image_block_words(enc, m, n, p).ok_or_else(|| {
            TallyFileError::Corrupt(format!(
                "image block: encoding {enc} with {m} entries does not fit the layout"
            ))
        })?;
        (enc, m, words)
    };
    let expected = (|| {
        let body = totals_words(n, image_words, a)?
            .checked_add(batch_words(n)?.checked_mul(nb)?)?
            .checked_mul(8)?;
        totals_offset
            .checked_add(body)?
            .checked_add(CHECKSUM_LEN as u64)
    })()
    .ok_or_else(bad_size)?;
    // Version 3: the sections' count word at least.
    let expected = if version >= 3 {
        expected.checked_add(8).ok_or_else(bad_size)?
    } else {
        expected
    };
    if (bytes.len() as u64) < expected {
        return Err(TallyFileError::Truncated {
            found: bytes.len() as u64,
            expected,
        });
    }
    if version < 3 && bytes.len() as u64 > expected {
        return Err(TallyFileError::Corrupt(format!(
            "{} bytes where its header promises {expected} (trailing data)",
            bytes.len()
        )));
    }
    let body_end = bytes.len() - CHECKSUM_LEN;
    if Sha256::digest(&bytes[..body_end]).as_slice() != &bytes[body_end..] {
        return Err(TallyFileError::Corrupt(
            "SHA-256 checksum mismatch (a byte changed since it was written)".into(),
        ));
    }
    let header: TallyHeader =
        postcard::from_bytes(&bytes[PREAMBLE_LEN..PREAMBLE_LEN + header_len as usize])
            .map_err(|e| TallyFileError::Corrupt(format!("header does not decode ({e})")))?;
    let l = &header.layout;
    if (l.n_bins as u64, l.pixels as u64, l.angle_bins as u64) != (n, p, a)
        || header.grid_nm.len() as u64 != n
    {
        return Err(TallyFileError::Corrupt(
            "the header's layout disagrees with the preamble".into(),
        ));
    }
    let (n, p, a) = (n as usize, p as usize, a as usize);
    let mut r = Reader {
        bytes,
        pos: totals_offset as usize,
    };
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
    let mut sections = Sections::default();
    if version >= 3 {
        read_sections(&mut r, body_end, &header, &mut sections)?;
    }
    debug_assert_eq!(r.pos, body_end);
    let tally = Tally {
        header,
        totals,
        batches,
        sections,
    };
    check_consistent(&tally, photons)?;
    Ok(tally)
}

/// Decodes the sections between the reader and `end` (version 3): their
/// count, then each tag, length and payload, in strictly increasing tag
/// order, filling the last byte exactly.
fn read_sections(
    r: &mut Reader,
    end: usize,
    header: &TallyHeader,
    sections: &mut Sections,
) -> Result<(), TallyFileError> {
    let bad = |what: String| TallyFileError::Corrupt(format!("sections: {what}"));
    let count = r.u64();
    let mut last: Option<[u8; 8]> = None;
    for _ in 0..count {
        if end - r.pos < 16 {
            return Err(bad(format!(
                "{count} sections promised, the file ends first"
            )));
        }
        let tag: [u8; 8] = r.bytes[r.pos..r.pos + 8].try_into().unwrap();
        r.pos += 8;
        let words = r.u64();
        if last.is_some_and(|l| l >= tag) {
            return Err(bad("not in strictly increasing tag order".into()));
        }
        last = Some(tag);
        let len = words
            .checked_mul(8)
            .filter(|&l| l <= (end - r.pos) as u64)
            .ok_or_else(|| {
                bad(format!(
                    "section `{}` is longer than the file",
                    tag_text(&tag)
                ))
            })? as usize;
        let payload = r.u64s(len / 8);
        sections.decode(tag, &payload, header)?;
    }
    if r.pos != end {
        return Err(TallyFileError::Corrupt(format!(
            "{} bytes of trailing data after its sections",
            end - r.pos
        )));
    }
    Ok(())
}

/// Decodes the image block at the reader (its size was checked).
fn read_image(
    r: &mut Reader,
    version: u32,
    enc: u64,
    m: usize,
    pixels: usize,
    n: usize,
) -> Result<Vec<u64>, TallyFileError> {
    if version >= 2 {
        r.pos += 16;
    }
    let bad = |what: &str| TallyFileError::Corrupt(format!("image block: {what}"));
    match enc {
        IMAGE_DENSE => Ok(r.u64s(m)),
        IMAGE_PIXELS | IMAGE_ENTRIES => {
            let (limit, width) = if enc == IMAGE_PIXELS {
                (pixels, n)
            } else {
                (pixels * n, 1)
            };
            let idx = r.u64s(m);
            if idx.windows(2).any(|w| w[0] >= w[1])
                || idx.last().is_some_and(|&i| i as usize >= limit)
            {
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
    if t.totals.photons > MAX_PHOTONS {
        return bad(format!(
            "{} photons, more than a tally can hold ({})",
            t.totals.photons, MAX_PHOTONS
        ));
    }
    if t.totals
        .buckets
        .iter()
        .fold(t.sections.extra_ended_total(), |s, &v| s.saturating_add(v))
        != t.totals.photons
    {
        return bad("its buckets do not add up to its photon count".into());
    }
    if t.batches
        .windows(2)
        .any(|w| w[0].batch_index >= w[1].batch_index)
    {
        return bad("batch records are not in strictly increasing batch order".into());
    }
    let max_batches = n_batches(MAX_PHOTONS, h.batch_photons);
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
            return bad(format!(
                "batch {} holds {} photons (batches hold 1 … {})",
                b.batch_index, b.photons, h.batch_photons
            ));
        }
        if b.buckets
            .iter()
            .fold(t.sections.extra_ended(b.batch_index), |s, &v| {
                s.saturating_add(v)
            })
            != b.photons
        {
            return bad(format!(
                "the buckets of batch {} do not add up to its photons",
                b.batch_index
            ));
        }
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        if b.face_spectra
            .iter()
            .chain([&b.center_spectrum])
            .flatten()
            .any(|x| !(x.is_finite() && *x >= 0.0))
        {
            return bad(format!(
                "batch {} holds a value that is negative or not a finite number",
                b.batch_index
            ));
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
        e => TallyFileError::File {
            path: path.to_path_buf(),
            error: Box::new(e),
        },
    }
}

/// Reads and checks a tally file; errors name the file.
pub fn read_tally_file(path: &Path) -> Result<Tally, TallyFileError> {
    let bytes = std::fs::read(path).map_err(|error| TallyFileError::Io {
        path: path.to_path_buf(),
        error,
    })?;
    read_tally(&bytes).map_err(|e| in_file(path, e))
}

/// Encodes a tally and writes it atomically to `path`.
pub fn write_tally_file(path: &Path, tally: &Tally) -> Result<(), TallyFileError> {
    write_atomic(path, &write_tally_bytes(tally))
}
