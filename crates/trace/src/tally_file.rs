//! The `.tally` file: a [`Tally`] as bytes, and the atomic writes of tallies
//! and their `<tally>.run.json` sidecars. This is the trace crate's one I/O
//! module (bytes in/out, plus [`write_tally_file`] / [`read_tally_file`] /
//! [`write_run_sidecar`] for paths); the runner and the transport do none.
//!
//! # Format
//!
//! Version 1. All integers are little-endian; "u64 block" means consecutive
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
//! | `T` | 8 · (11 + 3n + n + p²n + an) | totals, u64 block (below) |
//! | then | B · 8 · (12 + 4n) | batch records (below), in increasing batch index |
//! | end − 32 | 32 | SHA-256 of every byte before it |
//!
//! Totals block (u64, spectral arrays in fixed point: value = stored / 2^32,
//! see [`crate::tally`]): `photons`; `buckets[7]` in [`crate::tally::Bucket`]
//! order (exit.top, exit.side, exit.bottom, absorbed.die, absorbed.substrate,
//! absorbed.medium, truncated); `events[3]` (scatter, fluoresce, interface);
//! `face_spectra` top, side, bottom (`n` each); `center_spectrum` (`n`);
//! `image` (`p·p·n`, index `(iy·p + ix)·n + k`); `angular` (`a·n`, index
//! `θbin·n + k`).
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
//! n, p, a, nb, photons, T = np.frombuffer(raw, "<u8", count=6, offset=16)
//! off_image = T + 8 * (11 + 4 * n)
//! image = np.frombuffer(raw, "<u8", count=p * p * n, offset=off_image)
//! image = image.reshape(p, p, n) / 2.0**32 / photons   # [iy, ix, k], per launched photon
//! ```

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::tally::{BatchSummary, Tally, TallyHeader, TallyTotals, N_BUCKETS, N_EVENTS};

/// The 8 bytes every tally file starts with.
pub const TALLY_MAGIC: &[u8; 8] = b"STOKESTL";
/// The format version this build writes and reads.
pub const TALLY_FORMAT_VERSION: u32 = 1;
/// Bytes before the postcard header.
pub const PREAMBLE_LEN: usize = 64;
const CHECKSUM_LEN: usize = 32;

/// Why a tally could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum TallyFileError {
    #[error("not a stokes tally file (it does not start with `STOKESTL`, found {found:?}): check the file name")]
    Foreign { found: String },
    #[error(
        "tally format version {found}, but this stokes reads version {supported}: \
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

/// Number of u64 words of the totals block.
fn totals_words(n: u64, p: u64, a: u64) -> Option<u64> {
    let img = p.checked_mul(p)?.checked_mul(n)?;
    let ang = a.checked_mul(n)?;
    (1 + N_BUCKETS as u64 + N_EVENTS as u64).checked_add(n.checked_mul(4)?)?.checked_add(img)?.checked_add(ang)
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
    let words = totals_words(n, p, a).expect("tally size fits u64") as usize;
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
    for arr in t.face_spectra.iter().chain([&t.center_spectrum, &t.image, &t.angular]) {
        for &v in arr {
            put_u64(&mut out, v);
        }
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
/// checksum, header, and that the batch records add up to the totals.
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
    if version != TALLY_FORMAT_VERSION {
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
    let expected = (|| {
        let body = totals_words(n, p, a)?.checked_add(batch_words(n)?.checked_mul(nb)?)?.checked_mul(8)?;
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
        image: r.u64s(p * p * n),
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

/// The batch records must be in strictly increasing order and add up to the
/// totals' photons, buckets and events.
fn check_consistent(t: &Tally, preamble_photons: u64) -> Result<(), TallyFileError> {
    if t.totals.photons != preamble_photons {
        return Err(TallyFileError::Corrupt("photons in the preamble and the totals differ".into()));
    }
    if t.batches.windows(2).any(|w| w[0].batch_index >= w[1].batch_index) {
        return Err(TallyFileError::Corrupt("batch records are not in strictly increasing batch order".into()));
    }
    let mut photons = 0u64;
    let mut buckets = [0u64; N_BUCKETS];
    let mut events = [0u64; N_EVENTS];
    for b in &t.batches {
        photons = photons.wrapping_add(b.photons);
        for (sum, v) in buckets.iter_mut().zip(b.buckets) {
            *sum = sum.wrapping_add(v);
        }
        for (sum, v) in events.iter_mut().zip(b.events) {
            *sum = sum.wrapping_add(v);
        }
    }
    if photons != t.totals.photons || buckets != t.totals.buckets || events != t.totals.events {
        return Err(TallyFileError::Corrupt("the batch records do not add up to the totals".into()));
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

/// Writes `bytes` to `path` atomically: a temporary file in the same
/// directory, fsync, rename over `path`, fsync of the directory. A reader (or
/// `make`) sees either the old file or the whole new one, never a part.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), TallyFileError> {
    let io = |error| TallyFileError::Io { path: path.to_path_buf(), error };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name =
        path.file_name().ok_or_else(|| io(std::io::Error::new(std::io::ErrorKind::InvalidInput, "not a file name")))?;
    let tmp = dir.join(format!(".{}.tmp.{}", name.to_string_lossy(), std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)?;
        if let Ok(d) = std::fs::File::open(&dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io)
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
    let mut s = tally_path.as_os_str().to_owned();
    s.push(".run.json");
    PathBuf::from(s)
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
