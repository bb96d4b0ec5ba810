//! Shared support of the tally tests: a small layout and header, and tallies
//! filled batch by batch with fake photons drawn from a seeded generator (so
//! the format is tested without the transport or the runner).

#![allow(dead_code)]

use tally::{
    BatchTally, Bucket, Carried, DVec3, EventKind, ExitFace, Mode, Tally, TallyHeader, TallyLayout,
};
use testkit::SplitMix64;

pub fn layout() -> TallyLayout {
    TallyLayout {
        n_bins: 8,
        pixels: 4,
        angle_bins: 3,
        central_zone_mm: [1.0, 1.0],
        image_half_extent_mm: [1.25, 1.25],
    }
}

pub fn header(seed: u64, batch_photons: u64) -> TallyHeader {
    TallyHeader {
        scene_hash: [7; 32],
        scene_name: "fake".into(),
        seed,
        mode: Mode::Poly,
        batch_photons,
        grid_nm: (0..8).map(|k| 400.0 + 50.0 * k as f64).collect(),
        layout: layout(),
        power_in_w: 1.0,
        source_photon_pdf: vec![0.125; 8],
        volume_fraction: Some(0.12),
        producer: "stokes test".into(),
    }
}

/// A deterministic stand-in for the transport: every photon ends in one
/// bucket; escapes carry a random poly spectrum or a mono bin with
/// fractional weight in [0.5, 1.5), from a random exit point and direction.
/// `uniform` draws the uniform numbers in [0, 1) (the tally tests use
/// SplitMix64, the runner tests the run's own stream).
pub fn fake_batch(uniform: &mut dyn FnMut() -> f64, photons: u64, out: &mut BatchTally) {
    let n = out.layout.n_bins;
    let mut spectrum = vec![0.0; n];
    for _ in 0..photons {
        out.count_event(EventKind::Scatter);
        let u = uniform();
        if u < 0.15 {
            out.record_end(Bucket::AbsorbedDie);
            continue;
        }
        if u < 0.2 {
            out.record_end(Bucket::AbsorbedMedium);
            out.count_event(EventKind::Fluoresce);
            continue;
        }
        let face = if u < 0.75 {
            ExitFace::Top
        } else if u < 0.95 {
            ExitFace::Side
        } else {
            ExitFace::Bottom
        };
        let p = DVec3::new(2.5 * uniform() - 1.25, 2.5 * uniform() - 1.25, 0.255);
        let cz = 2.0 * uniform() - 1.0;
        let dir = DVec3::new((1.0 - cz * cz).sqrt(), 0.0, cz);
        let weight = 0.5 + uniform();
        if uniform() < 0.5 {
            let mut s = 0.0;
            for x in spectrum.iter_mut() {
                *x = uniform();
                s += *x;
            }
            spectrum.iter_mut().for_each(|x| *x /= s);
            out.record_escape(
                face,
                p,
                dir,
                Carried::Spectrum {
                    spectrum: &spectrum,
                    weight,
                },
            );
        } else {
            let bin = (uniform() * n as f64) as usize;
            out.record_escape(face, p, dir, Carried::Bin { bin, weight });
        }
    }
    out.photons += photons;
}

/// The batches b with b mod count = index (as a run's `--shard I/N`).
#[derive(Debug, Clone, Copy)]
pub struct Shard {
    pub index: u64,
    pub count: u64,
}

impl Shard {
    pub const ALL: Shard = Shard { index: 0, count: 1 };
}

/// `tally` with the batches of a run of `photons` photons that `shard`
/// holds added, each from its own stream of (seed, batch).
pub fn filled(mut tally: Tally, photons: u64, shard: Shard) -> Tally {
    let batch_photons = tally.header.batch_photons;
    let mut out = BatchTally::new(tally.header.layout.clone());
    for b in
        (0..tally::n_batches(photons, batch_photons)).filter(|b| b % shard.count == shard.index)
    {
        out.clear();
        let mut rng = SplitMix64(tally.header.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ b);
        fake_batch(&mut || rng.next_f64(), batch_photons, &mut out);
        tally.add_batch(b, &out).unwrap();
    }
    tally
}
