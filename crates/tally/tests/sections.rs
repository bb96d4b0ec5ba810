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
        let mut b = ReweightBatch::new(&scales, n, &Default::default());
        for p in 0..(3 + i % 7) {
            let end = if p % 3 == 0 {
                PhotonEnd::Ended(Bucket::AbsorbedDie)
            } else {
                PhotonEnd::Escaped {
                    face: ExitFace::Top,
                    in_center: p % 2 == 0,
                    bin: ((i + p) % n as u64) as usize,
                    direction_z: 1.0,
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

/// The balance heuristic of a mixture of anchor runs is a partition of
/// unity: for any path (n_p particle events, optical depth τ̃ per unit
/// volume fraction) and any target c, the anchors' weights W_k(c) (each
/// run at cₖ seeing τ_p = cₖ τ̃) satisfy Σₖ (p_{cₖ}/p_c) W_k(c) = 1 whatever
/// the shares πₖ, which is what makes the sum of the runs' parts
/// (each over its own photon count) unbiased; this run's own
/// weight never exceeds the plain w(s); a section with a mixture is
/// version 3 and survives its encoding, one without stays version 2.
#[test]
fn mixture_weights_are_a_partition_of_unity_and_round_trip() {
    use tally::reweight::{
        Mixture, Reweight, ReweightBatch, ReweightParts, RingProjections, VERSION_2, VERSION_3,
    };
    let anchors = [0.01, 0.04, 0.09, 0.16];
    let shares = [0.1, 0.2, 0.3, 0.4];
    let targets = [0.0, 0.005, 0.02, 0.06, 0.12, 0.2];
    let n = 3;
    let batches: Vec<ReweightBatch> = anchors
        .iter()
        .map(|&c0| {
            let m = Mixture::new(
                anchors
                    .iter()
                    .map(|&c| if c == c0 { 1.0 } else { c / c0 })
                    .collect(),
                shares.to_vec(),
            )
            .unwrap();
            let scales: Vec<f64> = targets.iter().map(|c| c / c0).collect();
            let parts = ReweightParts {
                mixture: Some(m),
                ..Default::default()
            };
            ReweightBatch::new(&scales, n, &parts)
        })
        .collect();
    let plain: Vec<ReweightBatch> = anchors
        .iter()
        .map(|&c0| ReweightBatch::new(&targets.map(|c| c / c0), n, &Default::default()))
        .collect();
    // ln p_c(path) up to a constant: n ln c − c τ̃.
    let ln_p = |c: f64, n_p: u32, tau1: f64| {
        if n_p == 0 {
            -c * tau1
        } else {
            n_p as f64 * c.ln() - c * tau1
        }
    };
    for n_p in [0u32, 1, 5, 37, 80] {
        for tau1 in [0.0, 50.0, 308.0, 900.0] {
            for (j, &c) in targets.iter().enumerate() {
                if c == 0.0 && n_p > 0 {
                    continue; // p_0 = 0 for a path with a particle event
                }
                let mut sum = 0.0;
                for (k, &ck) in anchors.iter().enumerate() {
                    let w = batches[k].weight(j, n_p, ck * tau1);
                    let w_plain = plain[k].weight(j, n_p, ck * tau1);
                    assert!(
                        w <= w_plain * (1.0 + 1e-12),
                        "n {n_p} τ̃ {tau1} c {c} anchor {ck}"
                    );
                    sum += (ln_p(ck, n_p, tau1) - ln_p(c, n_p, tau1)).exp() * w;
                }
                assert!(
                    (sum - 1.0).abs() < 1e-9,
                    "n {n_p} τ̃ {tau1} c {c}: Σ = {sum}"
                );
            }
        }
    }
    let header = header(5, 250);
    let nb = header.layout.n_bins;
    let m = Mixture::new(vec![0.25, 1.0, 2.25, 4.0], vec![0.25; 4]).unwrap();
    // With the mixture, the reflector's bucket and two far-field rings of
    // two projections: a reflector absorption and an escape down (ring 1).
    let parts = ReweightParts {
        mixture: Some(m.clone()),
        reflector: true,
        rings: Some(RingProjections {
            theta_bins: 2,
            weights: vec![vec![1.0; nb], (0..nb).map(|k| k as f64).collect()],
        }),
    };
    let scales = [0.5, 1.0, 1.5];
    let mut r = Reweight::new(scales.to_vec(), nb).with_parts(parts.clone());
    let mut b = ReweightBatch::new(&scales, nb, &parts);
    b.record(
        3,
        2.5,
        tally::reweight::PhotonEnd::Ended(tally::Bucket::AbsorbedDie),
    );
    b.record(
        0,
        0.0,
        tally::reweight::PhotonEnd::Ended(tally::Bucket::AbsorbedReflector),
    );
    b.record(
        0,
        0.0,
        tally::reweight::PhotonEnd::Escaped {
            face: tally::ExitFace::Bottom,
            in_center: false,
            bin: 2,
            direction_z: -0.5,
        },
    );
    // E = 1 + 2·2 per factor: [reflector, ring0 (q0, q1), ring1 (q0, q1)].
    assert_eq!(b.extra.len(), 3 * 5);
    let w0 = b.weight(1, 0, 0.0);
    assert_eq!(b.extra[5..10], [w0, 0.0, 0.0, w0, 2.0 * w0]);
    assert_eq!(b.buckets[7 + tally::Bucket::ExitBottom as usize], w0);
    r.add_batch(0, &b).unwrap();
    let mut words = Vec::new();
    r.encode(&mut words);
    assert_eq!(words[0], VERSION_3);
    let back = Reweight::decode(&mut Words::new(*b"REWEIGHT", &words), &header).unwrap();
    assert_eq!(back, r);
    // A batch of other parts is refused; a section without any is version 2.
    let other = ReweightBatch::new(&scales, nb, &Default::default());
    assert!(r.add_batch(1, &other).is_err());
    let mut words = Vec::new();
    Reweight::new(scales.to_vec(), nb).encode(&mut words);
    assert_eq!(words[0], VERSION_2);
    // Mixtures that cannot be: no anchor at 1, unordered, bad shares.
    for (a, s) in [
        (vec![0.5, 2.0], vec![0.5, 0.5]),
        (vec![2.0, 1.0], vec![0.5, 0.5]),
        (vec![1.0, 2.0], vec![0.5, 0.6]),
        (vec![1.0], vec![1.0]),
    ] {
        assert!(Mixture::new(a.clone(), s).is_err(), "{a:?}");
    }
}
