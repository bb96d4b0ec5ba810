//! Optional parts of a tally that only some runs have (a far-field, the
//! reweighted tallies of a curve, …), stored as tagged sections after the
//! batch records of a version-3 file, so a run that has none of them writes
//! exactly the version-2 bytes of before.
//!
//! # Format
//!
//! After the last batch record and before the checksum, a version-3 file
//! has `u64 S` (the number of sections), then S sections in increasing tag
//! order (bytes compared), each:
//!
//! | size | content |
//! |---|---|
//! | 8 | tag, ASCII, right-padded with spaces (e.g. `FARFIELD`) |
//! | 8 | `W`, u64: words of the payload |
//! | 8 · W | payload, u64 words (an f64 is its IEEE-754 bits) |
//!
//! Each section's payload is described in the module of its type. A reader
//! refuses a tag it does not know (a newer stokes wrote the file) rather than
//! drop what it holds.
//!
//! # Adding a section
//!
//! A type implementing [`TallySection`] (its tag, its payload, how two
//! shards of one run merge) becomes a field of [`Sections`]; its per-batch
//! part (what a batch accumulates, if anything) a field of
//! [`BatchSections`]. Each field adds one line to the four functions below.

use std::fmt::Debug;

use crate::batch::{BatchTally, Carried};
use crate::error::TallyFileError;
use crate::farfield::{BatchFarField, FarField};
use crate::reflector::ReflectorAbsorbed;
use crate::reweight::{Reweight, ReweightBatch};
use crate::spot_blocks::SpotBlocks;
use crate::total::{TallyError, TallyHeader};
use glam::DVec3;

/// One optional part of a tally, stored as a tagged section (see `# Format`).
pub trait TallySection: Clone + Debug + PartialEq + Sized {
    /// The section's tag in the file: 8 ASCII bytes.
    const TAG: [u8; 8];
    /// Appends the payload words.
    fn encode(&self, out: &mut Vec<u64>);
    /// Decodes the payload (all of `words` must be used), checking it
    /// against the tally's header.
    fn decode(words: &mut Words<'_>, header: &TallyHeader) -> Result<Self, TallyFileError>;
    /// Adds the section of another shard of the same run (disjoint batches),
    /// exactly: the result is what one run over both would have written.
    fn merge(&mut self, other: &Self) -> Result<(), TallyError>;
}

/// A checked cursor over a section's payload words.
#[derive(Debug)]
pub struct Words<'a> {
    tag: [u8; 8],
    words: &'a [u64],
    pos: usize,
}

impl<'a> Words<'a> {
    /// A cursor over the payload of section `tag`.
    pub fn new(tag: [u8; 8], words: &'a [u64]) -> Self {
        Self { tag, words, pos: 0 }
    }

    /// The error of a payload that does not fit its section.
    pub fn corrupt(&self, what: impl std::fmt::Display) -> TallyFileError {
        TallyFileError::Corrupt(format!("section {}: {what}", tag_text(&self.tag)))
    }

    /// The next `n` words, or an error naming the section when fewer are left.
    pub fn take(&mut self, n: usize) -> Result<&'a [u64], TallyFileError> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.words.len())
            .ok_or_else(|| self.corrupt("its payload is shorter than its content"))?;
        let s = &self.words[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    /// The next word.
    pub fn u64(&mut self) -> Result<u64, TallyFileError> {
        Ok(self.take(1)?[0])
    }

    /// The next `n` words as f64 (their IEEE-754 bits), each finite.
    pub fn f64s(&mut self, n: usize) -> Result<Vec<f64>, TallyFileError> {
        let v: Vec<f64> = self.take(n)?.iter().map(|&w| f64::from_bits(w)).collect();
        if v.iter().any(|x| !x.is_finite()) {
            return Err(self.corrupt("it holds a value that is not a finite number"));
        }
        Ok(v)
    }

    /// Words not yet read.
    pub fn remaining(&self) -> usize {
        self.words.len() - self.pos
    }
}

/// A tag as text for messages (non-ASCII bytes escaped).
pub fn tag_text(tag: &[u8; 8]) -> String {
    tag.escape_ascii().to_string().trim_end().to_string()
}

/// Appends one section (tag, length, payload) to `out` as bytes.
pub fn put_section<T: TallySection>(section: &T, out: &mut Vec<u8>) {
    let mut words = Vec::new();
    section.encode(&mut words);
    out.extend_from_slice(&T::TAG);
    out.extend_from_slice(&(words.len() as u64).to_le_bytes());
    for w in words {
        out.extend_from_slice(&w.to_le_bytes());
    }
}

/// Decodes the payload of a section of type `T`, requiring that it uses
/// every word.
pub fn decode_section<T: TallySection>(
    words: &[u64],
    header: &TallyHeader,
) -> Result<T, TallyFileError> {
    let mut w = Words::new(T::TAG, words);
    let s = T::decode(&mut w, header)?;
    if w.remaining() != 0 {
        return Err(w.corrupt(format!("{} words left after its content", w.remaining())));
    }
    Ok(s)
}

/// The optional parts of a [`crate::Tally`]; none by default. Each is a
/// [`TallySection`] of the file.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Sections {
    /// `FARFIELD`: the far-field over the whole sphere ([`crate::farfield`]).
    pub farfield: Option<FarField>,
    /// `REWEIGHT`: the per-scale-factor tallies of a curve ([`crate::reweight`]).
    pub reweight: Option<Reweight>,
    /// `REFLECTR`: photons absorbed by a reflector cup's wall
    /// ([`crate::reflector`]); present exactly when the scene has one.
    pub reflector: Option<ReflectorAbsorbed>,
    /// `SPOTBLKS`: the image channel and angular projections per block of
    /// batches, for the spot's and the angular table's standard errors
    /// ([`crate::spot_blocks`]); filled from the batch's own image and
    /// angular rows, so it has no per-batch part.
    pub spot_blocks: Option<SpotBlocks>,
}

/// What one batch accumulates for the optional parts of its tally.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BatchSections {
    /// The batch's far-field part (when the run has a far-field).
    pub farfield: Option<BatchFarField>,
    /// The batch's reweighted tallies (when the run reweights; created by
    /// the transport at the batch's first photon).
    pub reweight: Option<ReweightBatch>,
    /// Photons of the batch absorbed by the reflector wall (when the
    /// tally has a reflector).
    pub reflector_absorbed: Option<u64>,
}

impl Sections {
    /// Whether the tally has no optional part (it is then written as
    /// version 2, byte for byte as before sections existed).
    pub fn is_empty(&self) -> bool {
        self.farfield.is_none()
            && self.reweight.is_none()
            && self.reflector.is_none()
            && self.spot_blocks.is_none()
    }

    /// Photons of batch `index` that ended outside the seven fixed buckets
    /// (absorbed by the reflector wall).
    pub fn extra_ended(&self, index: u64) -> u64 {
        self.reflector.as_ref().map_or(0, |r| r.of_batch(index))
    }

    /// Photons of all batches that ended outside the seven fixed buckets.
    pub fn extra_ended_total(&self) -> u64 {
        self.reflector.as_ref().map_or(0, |r| r.total)
    }

    /// The empty batch part of these sections (what a batch accumulates).
    pub fn new_batch(&self) -> BatchSections {
        BatchSections {
            farfield: self.farfield.as_ref().map(FarField::new_batch),
            reweight: None,
            reflector_absorbed: self.reflector.as_ref().map(|_| 0),
        }
    }

    /// Appends the sections in increasing tag order, without their count.
    pub(crate) fn encode(&self, out: &mut Vec<u8>) -> u64 {
        let mut count = 0;
        if let Some(f) = &self.farfield {
            put_section(f, out);
            count += 1;
        }
        if let Some(r) = &self.reflector {
            put_section(r, out);
            count += 1;
        }
        if let Some(r) = &self.reweight {
            put_section(r, out);
            count += 1;
        }
        if let Some(s) = &self.spot_blocks {
            put_section(s, out);
            count += 1;
        }
        count
    }

    /// Decodes one section of the file into its field.
    pub(crate) fn decode(
        &mut self,
        tag: [u8; 8],
        words: &[u64],
        header: &TallyHeader,
    ) -> Result<(), TallyFileError> {
        if tag == FarField::TAG {
            self.farfield = Some(decode_section(words, header)?);
            return Ok(());
        }
        if tag == Reweight::TAG {
            self.reweight = Some(decode_section(words, header)?);
            return Ok(());
        }
        if tag == ReflectorAbsorbed::TAG {
            self.reflector = Some(decode_section(words, header)?);
            return Ok(());
        }
        if tag == SpotBlocks::TAG {
            self.spot_blocks = Some(decode_section(words, header)?);
            return Ok(());
        }
        Err(TallyFileError::Corrupt(format!(
            "it holds a section `{}` this stokes does not know (a newer stokes wrote it?): \
             read it with the stokes that wrote it",
            tag_text(&tag)
        )))
    }

    /// Adds another shard's sections (see [`TallySection::merge`]); both
    /// tallies must have the same parts.
    pub(crate) fn merge(&mut self, other: &Sections) -> Result<(), TallyError> {
        match (&mut self.farfield, &other.farfield) {
            (Some(a), Some(b)) => a.merge(b)?,
            (None, None) => {}
            _ => return Err(TallyError::HeaderMismatch("far-field (one has it)".into())),
        }
        match (&mut self.reflector, &other.reflector) {
            (Some(a), Some(b)) => a.merge(b)?,
            (None, None) => {}
            _ => return Err(TallyError::HeaderMismatch("reflector (one has it)".into())),
        }
        match (&mut self.reweight, &other.reweight) {
            (Some(a), Some(b)) => a.merge(b)?,
            (None, None) => {}
            _ => {
                return Err(TallyError::HeaderMismatch(
                    "reweighting (one tally has `--reweight`, the other not)".into(),
                ))
            }
        }
        match (&mut self.spot_blocks, &other.spot_blocks) {
            (Some(a), Some(b)) => a.merge(b)?,
            (None, None) => {}
            _ => {
                return Err(TallyError::HeaderMismatch(
                    "spot blocks (one tally has `--spot-blocks`, the other not)".into(),
                ))
            }
        }
        Ok(())
    }

    /// Adds a batch's part (checked like the rest of the batch): its
    /// section parts, and what a section takes from the batch's own arrays.
    pub(crate) fn add_batch(&mut self, index: u64, batch: &BatchTally) -> Result<(), TallyError> {
        let b = &batch.sections;
        match (&mut self.farfield, &b.farfield) {
            (Some(f), Some(bf)) => f.add_batch(index, bf)?,
            (None, None) => {}
            _ => {
                return Err(TallyError::BadBatch {
                    batch: index,
                    what: "its far-field part does not match the tally's".into(),
                })
            }
        }
        match (&mut self.reflector, b.reflector_absorbed) {
            (Some(r), Some(a)) => r.add_batch(index, a),
            (None, None) => {}
            _ => {
                return Err(TallyError::BadBatch {
                    batch: index,
                    what: "its reflector part does not match the tally's".into(),
                })
            }
        }
        match (&mut self.reweight, &b.reweight) {
            (Some(t), Some(rb)) => t.add_batch(index, rb)?,
            (None, None) => {}
            (t, _) => {
                return Err(TallyError::BadBatch {
                    batch: index,
                    what: format!(
                        "it {} reweighted tallies and the tally {}",
                        if t.is_some() { "lacks" } else { "has" },
                        if t.is_some() { "has them" } else { "has none" }
                    ),
                })
            }
        }
        if let Some(s) = &mut self.spot_blocks {
            s.add_batch(index, batch)?;
        }
        Ok(())
    }
}

impl BatchSections {
    /// Zero everything, keeping allocations.
    pub fn clear(&mut self) {
        if let Some(f) = &mut self.farfield {
            f.clear();
        }
        if let Some(r) = &mut self.reweight {
            r.clear();
        }
        if let Some(a) = &mut self.reflector_absorbed {
            *a = 0;
        }
    }

    /// A photon escaped for good in unit direction `direction`.
    #[inline]
    pub fn record_escape(&mut self, direction: DVec3, carried: Carried<'_>) {
        if let Some(f) = &mut self.farfield {
            f.record(direction, carried);
        }
    }
}
