//! The reflector section (`REFLECTR`): the photons absorbed by the wall of
//! a reflector cup, the bucket `absorbed.reflector`. A tally of a scene
//! without a reflector has no such section, so its bytes are those of
//! before the bucket existed (the seven buckets of [`crate::Bucket::ALL`]
//! stay the fixed part of every record); a tally of a scene with one always
//! has it (0 absorbed included), and its photons then end in the seven
//! buckets plus this one.
//!
//! # Format
//! Payload words (u64):
//!
//! | words | content |
//! |---|---|
//! | 1 | photons absorbed by the wall, all batches |
//! | 1 | `R`, batch records |
//! | 2 · R | per record: `batch_index` (strictly increasing), photons absorbed in that batch |
//!
//! Every batch of the tally has a record (0 included), so each batch's
//! buckets plus its record add up to its photons.

use crate::error::TallyFileError;
use crate::section::{TallySection, Words};
use crate::total::{TallyError, TallyHeader};

/// Photons absorbed by the reflector wall: the total and per batch.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ReflectorAbsorbed {
    /// All batches.
    pub total: u64,
    /// (batch index, photons absorbed in it), in increasing batch index.
    pub batches: Vec<(u64, u64)>,
}

impl ReflectorAbsorbed {
    /// Photons of batch `index` absorbed by the wall (0 if it has no record).
    pub fn of_batch(&self, index: u64) -> u64 {
        self.batches
            .binary_search_by_key(&index, |r| r.0)
            .map_or(0, |i| self.batches[i].1)
    }

    pub(crate) fn add_batch(&mut self, index: u64, absorbed: u64) {
        self.total += absorbed;
        let pos = self.batches.partition_point(|r| r.0 < index);
        self.batches.insert(pos, (index, absorbed));
    }
}

impl TallySection for ReflectorAbsorbed {
    const TAG: [u8; 8] = *b"REFLECTR";

    fn encode(&self, out: &mut Vec<u64>) {
        out.push(self.total);
        out.push(self.batches.len() as u64);
        for &(i, a) in &self.batches {
            out.push(i);
            out.push(a);
        }
    }

    fn decode(w: &mut Words<'_>, _header: &TallyHeader) -> Result<Self, TallyFileError> {
        let total = w.u64()?;
        let records = w.u64()? as usize;
        if records > w.remaining() / 2 {
            return Err(w.corrupt(format!("{records} batch records do not fit its payload")));
        }
        let mut batches = Vec::with_capacity(records);
        let mut sum = 0u64;
        for i in 0..records {
            let index = w.u64()?;
            let absorbed = w.u64()?;
            if i > 0 && index <= batches.last().map_or(0, |r: &(u64, u64)| r.0) {
                return Err(w.corrupt("its batch records are not in increasing batch order"));
            }
            sum = sum.saturating_add(absorbed);
            batches.push((index, absorbed));
        }
        if sum != total {
            return Err(w.corrupt("its batch records do not add up to its total"));
        }
        Ok(Self { total, batches })
    }

    fn merge(&mut self, other: &Self) -> Result<(), TallyError> {
        self.total += other.total;
        self.batches.extend(other.batches.iter().copied());
        self.batches.sort_by_key(|r| r.0);
        Ok(())
    }
}
