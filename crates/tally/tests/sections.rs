//! The version-3 section framing of the tally file: a tally without
//! optional parts stays version 2; the framing round-trips a payload; a
//! reader refuses unknown, unordered, overlong and trailing sections with a
//! message that says which.

mod support;

use sha2::{Digest, Sha256};
use support::*;
use tally::section::{decode_section, put_section};
use tally::{read_tally, write_tally_bytes, Tally, TallyError, TallyHeader, TallySection, Words};

fn sample() -> Tally {
    filled(Tally::new(header(5, 250)), 2_000, Shard::ALL)
}

/// The file of `t` turned into version 3 with `sections` (raw bytes: count
/// word included) appended, checksummed again.
fn with_sections(t: &Tally, sections: &[u8]) -> Vec<u8> {
    let v2 = write_tally_bytes(t);
    let mut b = v2[..v2.len() - 32].to_vec();
    b[8..12].copy_from_slice(&3u32.to_le_bytes());
    b.extend_from_slice(sections);
    let digest = Sha256::digest(&b);
    b.extend_from_slice(&digest);
    b
}

fn section(tag: &[u8; 8], words: &[u64]) -> Vec<u8> {
    let mut s = tag.to_vec();
    s.extend_from_slice(&(words.len() as u64).to_le_bytes());
    words
        .iter()
        .for_each(|w| s.extend_from_slice(&w.to_le_bytes()));
    s
}

fn count(n: u64) -> Vec<u8> {
    n.to_le_bytes().to_vec()
}

fn err(bytes: &[u8]) -> String {
    read_tally(bytes).unwrap_err().to_string()
}

#[test]
fn a_tally_without_sections_is_written_as_version_2() {
    let t = sample();
    assert!(t.sections.is_empty());
    let bytes = write_tally_bytes(&t);
    assert_eq!(u32::from_le_bytes(bytes[8..12].try_into().unwrap()), 2);
}

#[test]
fn version_3_with_no_section_reads_as_the_same_tally() {
    let t = sample();
    assert_eq!(read_tally(&with_sections(&t, &count(0))).unwrap(), t);
}

#[test]
fn the_reader_refuses_bad_framing() {
    let t = sample();
    // A tag this build does not know.
    let e = err(&with_sections(
        &t,
        &[count(1), section(b"FUTURE  ", &[1, 2])].concat(),
    ));
    assert!(e.contains("`FUTURE`") && e.contains("does not know"), "{e}");
    // Fewer sections than promised.
    let e = err(&with_sections(&t, &count(2)));
    assert!(e.contains("2 sections promised"), "{e}");
    // A section longer than the file.
    let mut long = section(b"FUTURE  ", &[1]);
    long[8..16].copy_from_slice(&1000u64.to_le_bytes());
    let e = err(&with_sections(&t, &[count(1), long].concat()));
    assert!(e.contains("longer than the file"), "{e}");
    // Trailing bytes after the last section.
    let e = err(&with_sections(&t, &[count(0), vec![0u8; 8]].concat()));
    assert!(e.contains("trailing data after its sections"), "{e}");
    // The count word itself missing.
    let e = err(&with_sections(&t, &[]));
    assert!(e.contains("truncated"), "{e}");
}

/// A section type of the test alone: a counter and a list of f64.
#[derive(Debug, Clone, PartialEq)]
struct Probe {
    hits: u64,
    values: Vec<f64>,
}

impl TallySection for Probe {
    const TAG: [u8; 8] = *b"PROBE   ";
    fn encode(&self, out: &mut Vec<u64>) {
        out.push(self.hits);
        out.push(self.values.len() as u64);
        out.extend(self.values.iter().map(|v| v.to_bits()));
    }
    fn decode(w: &mut Words<'_>, _header: &TallyHeader) -> Result<Self, tally::TallyFileError> {
        let hits = w.u64()?;
        let n = w.u64()? as usize;
        Ok(Probe {
            hits,
            values: w.f64s(n)?,
        })
    }
    fn merge(&mut self, other: &Self) -> Result<(), TallyError> {
        self.hits += other.hits;
        Ok(())
    }
}

#[test]
fn the_framing_round_trips_a_payload_and_checks_its_length() {
    let h = sample().header;
    let p = Probe {
        hits: 7,
        values: vec![0.5, -2.25, 1e300],
    };
    let mut bytes = Vec::new();
    put_section(&p, &mut bytes);
    assert_eq!(&bytes[..8], b"PROBE   ");
    let words: Vec<u64> = bytes[16..]
        .chunks(8)
        .map(|c| u64::from_le_bytes(c.try_into().unwrap()))
        .collect();
    assert_eq!(
        u64::from_le_bytes(bytes[8..16].try_into().unwrap()),
        words.len() as u64
    );
    assert_eq!(decode_section::<Probe>(&words, &h).unwrap(), p);
    // One word too many, one too few, a non-finite value.
    let e = decode_section::<Probe>(&[words.clone(), vec![0]].concat(), &h).unwrap_err();
    assert!(e.to_string().contains("1 words left"), "{e}");
    let e = decode_section::<Probe>(&words[..words.len() - 1], &h).unwrap_err();
    assert!(
        e.to_string()
            .contains("section PROBE: its payload is shorter"),
        "{e}"
    );
    let mut nan = words.clone();
    nan[2] = f64::NAN.to_bits();
    let e = decode_section::<Probe>(&nan, &h).unwrap_err();
    assert!(e.to_string().contains("not a finite number"), "{e}");
}

/// The `REWEIGHT` records are blocks of K consecutive batches, K the
/// smallest power of two with every index below 64·K: 300 batches give
/// K = 8 and 38 records whose sums are the totals' (top-face spectrum),
/// and the section is the same whether the batches come in order, in
/// reverse, or as two shards (even and odd indices) merged; it survives
/// its own encoding.
#[test]
fn reweight_records_are_blocks_independent_of_order_and_sharding() {
    use tally::reweight::{PhotonEnd, Reweight, ReweightBatch, MAX_RECORDS};
    use tally::{Bucket, ExitFace};
    let scales = vec![0.8, 1.0, 1.2];
    let header = header(5, 250);
    let n = header.layout.n_bins;
    let batch = |i: u64| {
        let mut b = ReweightBatch::new(&scales, n);
        for p in 0..(3 + i % 7) {
            let end = if p % 3 == 0 {
                PhotonEnd::Ended(Bucket::AbsorbedDie)
            } else {
                PhotonEnd::Escaped {
                    face: ExitFace::Top,
                    in_center: p % 2 == 0,
                    bin: ((i + p) % n as u64) as usize,
                }
            };
            b.record((i % 5 + p) as u32, 0.1 * (i + p) as f64, end);
        }
        b
    };
    let of = |idx: &mut dyn Iterator<Item = u64>| {
        let mut r = Reweight::new(scales.clone(), n);
        for i in idx {
            r.add_batch(i, &batch(i)).unwrap();
        }
        r
    };
    let in_order = of(&mut (0..300));
    assert_eq!(in_order.block_batches, 8);
    assert_eq!(in_order.records.len(), 38);
    assert!(in_order.records.len() as u64 <= MAX_RECORDS);
    assert_eq!(of(&mut (0..300).rev()), in_order);
    let mut even = of(&mut (0..300).step_by(2));
    let odd = of(&mut (1..300).step_by(2));
    even.merge(&odd).unwrap();
    assert_eq!(even, in_order);
    for k in 0..n * scales.len() {
        let sum: u64 = in_order.records.iter().map(|r| r.top_spectrum[k]).sum();
        let (j, bin) = (k / n, k % n);
        assert_eq!(sum, in_order.face_spectra[j * 3 * n + bin], "entry {k}");
    }
    let mut words = Vec::new();
    in_order.encode(&mut words);
    let back = Reweight::decode(&mut Words::new(*b"REWEIGHT", &words), &header);
    assert_eq!(back.unwrap(), in_order);
}
