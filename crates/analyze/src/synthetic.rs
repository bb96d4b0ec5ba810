//! Synthetic tallies from a toy "white LED" with known answers, for tests,
//! demos and the CLI's hidden `--write-synthetic-tally` (so the analysis
//! chain can be exercised without transport).
//!
//! Model: each launched photon ends in a bucket with fixed probabilities
//! ([`SyntheticLed::bucket_probs`]). A top exit leaves from a spot that is a
//! mixture of a uniform square (half width `square_half_mm`, weight
//! `square_weight`) and a round Gaussian (σ `round_sigma_mm`, cut at the cap
//! radius); its wavelength is "blue" N(450 nm, 8.5 nm) with probability
//! `blue_fraction`, else "yellow" N(560 nm, 40 nm), truncated to the grid;
//! its direction is Lambertian about +z. Side and bottom exits get
//! horizontal / downward directions and the same spectrum. Photons are mono
//! (`Carried::Bin`, weight 1), recorded through the real
//! [`tally::BatchTally::record_escape`].

use glam::DVec3;
use tally::{
    BatchSummary, BatchTally, Bucket, ExitFace, Tally, TallyHeader, TallyLayout, TallyTotals,
};

/// Parameters of the toy LED.
#[derive(Debug, Clone)]
pub struct SyntheticLed {
    /// Photons launched in all.
    pub photons: u64,
    /// Photons per batch.
    pub batch_photons: u64,
    /// Seed of the toy's random draws (also the header's seed).
    pub seed: u64,
    /// Pixels along each side of the top-face image.
    pub pixels: usize,
    /// Polar-angle bins over [0°, 180°].
    pub angle_bins: usize,
    /// Grid: min, max, step in nm.
    pub grid: (f64, f64, f64),
    /// exit.top, exit.side, exit.bottom, absorbed.die, absorbed.substrate,
    /// absorbed.medium, truncated.
    pub bucket_probs: [f64; 7],
    /// Probability that a photon is "blue" (N(450 nm, 8.5 nm)), else "yellow".
    pub blue_fraction: f64,
    /// Half width of the uniform square of the spot, mm.
    pub square_half_mm: f64,
    /// Weight of the square in the spot mixture, in [0, 1].
    pub square_weight: f64,
    /// σ of the round Gaussian of the spot, mm.
    pub round_sigma_mm: f64,
    /// Cap radius, mm: cuts the Gaussian and sets the image's half extents.
    pub cap_radius_mm: f64,
    /// The header's volume fraction.
    pub volume_fraction: Option<f64>,
    /// The header's source power, W.
    pub power_in_w: f64,
}

impl Default for SyntheticLed {
    fn default() -> Self {
        Self {
            photons: 200_000,
            batch_photons: 5_000,
            seed: 1,
            pixels: 32,
            angle_bins: 18,
            grid: (380.0, 780.0, 5.0),
            bucket_probs: [0.5, 0.2, 0.05, 0.15, 0.0, 0.1, 0.0],
            blue_fraction: 0.3,
            square_half_mm: 0.5,
            square_weight: 0.8,
            round_sigma_mm: 0.6,
            cap_radius_mm: 1.25,
            volume_fraction: Some(0.12),
            power_in_w: 1.0,
        }
    }
}

/// SplitMix64 (Steele, Lea, Flood 2014): small, seedable, good enough here.
struct SplitMix(u64);

impl SplitMix {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

impl SyntheticLed {
    fn centers(&self) -> Vec<f64> {
        let (a, b, s) = self.grid;
        let n = ((b - a) / s).round() as usize;
        (0..=n).map(|i| a + i as f64 * s).collect()
    }

    /// Expected photons per bin of one top-exiting photon (the truncated
    /// Gaussian mixture integrated over the grid bins), for tests.
    pub fn expected_spectrum_per_bin(&self) -> Vec<f64> {
        let c = self.centers();
        let mut edges = vec![c[0]];
        edges.extend(c.windows(2).map(|w| 0.5 * (w[0] + w[1])));
        edges.push(*c.last().unwrap());
        let phi = |x: f64| 0.5 * (1.0 + erf(x / std::f64::consts::SQRT_2));
        let band = |mu: f64, s: f64| -> Vec<f64> {
            let tot = phi((edges[edges.len() - 1] - mu) / s) - phi((edges[0] - mu) / s);
            edges
                .windows(2)
                .map(|w| (phi((w[1] - mu) / s) - phi((w[0] - mu) / s)) / tot)
                .collect()
        };
        let b = band(450.0, 8.5);
        let y = band(560.0, 40.0);
        b.iter()
            .zip(&y)
            .map(|(b, y)| self.blue_fraction * b + (1.0 - self.blue_fraction) * y)
            .collect()
    }

    /// Builds the tally.
    pub fn tally(&self) -> Tally {
        let grid = self.centers();
        let n = grid.len();
        let layout = TallyLayout {
            n_bins: n,
            pixels: self.pixels,
            angle_bins: self.angle_bins,
            central_zone_mm: [1.0, 1.0],
            image_half_extent_mm: [self.cap_radius_mm, self.cap_radius_mm],
        };
        let mut totals = TallyTotals::new(&layout);
        let mut batches = Vec::new();
        let mut bt = BatchTally::new(layout.clone());
        let n_batches = self.photons.div_ceil(self.batch_photons);
        let (lo, hi) = (grid[0] - 0.5 * self.grid.2, grid[n - 1] + 0.5 * self.grid.2);
        for b in 0..n_batches {
            bt.clear();
            let mut rng = SplitMix(
                self.seed.wrapping_mul(0x2545_F491_4F6C_DD1D)
                    ^ b.wrapping_mul(0x9E37_79B9_7F4A_7C15),
            );
            let count = self
                .batch_photons
                .min(self.photons - b * self.batch_photons);
            for _ in 0..count {
                bt.photons += 1;
                let u = rng.uniform();
                let mut acc = 0.0;
                let mut bucket = Bucket::Truncated;
                for (i, p) in self.bucket_probs.iter().enumerate() {
                    acc += p;
                    if u < acc {
                        bucket = Bucket::ALL[i];
                        break;
                    }
                }
                let face = match bucket {
                    Bucket::ExitTop => ExitFace::Top,
                    Bucket::ExitSide => ExitFace::Side,
                    Bucket::ExitBottom => ExitFace::Bottom,
                    other => {
                        bt.record_end(other);
                        continue;
                    }
                };
                let lambda = loop {
                    let l = if rng.uniform() < self.blue_fraction {
                        450.0 + 8.5 * rng.normal()
                    } else {
                        560.0 + 40.0 * rng.normal()
                    };
                    if l >= grid[0] && l <= grid[n - 1] && l >= lo && l <= hi {
                        break l;
                    }
                };
                let bin = grid
                    .partition_point(|&c| c + 0.5 * self.grid.2 <= lambda)
                    .min(n - 1);
                let point = if rng.uniform() < self.square_weight {
                    DVec3::new(
                        (2.0 * rng.uniform() - 1.0) * self.square_half_mm,
                        (2.0 * rng.uniform() - 1.0) * self.square_half_mm,
                        0.3,
                    )
                } else {
                    loop {
                        let (x, y) = (
                            self.round_sigma_mm * rng.normal(),
                            self.round_sigma_mm * rng.normal(),
                        );
                        if x * x + y * y < self.cap_radius_mm * self.cap_radius_mm {
                            break DVec3::new(x, y, 0.3);
                        }
                    }
                };
                let cos_t = rng.uniform().sqrt();
                let sin_t = (1.0 - cos_t * cos_t).sqrt();
                let phi = std::f64::consts::TAU * rng.uniform();
                let dir = match face {
                    ExitFace::Top => DVec3::new(sin_t * phi.cos(), sin_t * phi.sin(), cos_t),
                    ExitFace::Side => DVec3::new(
                        cos_t * phi.cos(),
                        cos_t * phi.sin(),
                        sin_t * (rng.uniform() - 0.5),
                    )
                    .normalize(),
                    ExitFace::Bottom => DVec3::new(sin_t * phi.cos(), sin_t * phi.sin(), -cos_t),
                };
                bt.record_escape(face, point, dir, tally::Carried::Bin { bin, weight: 1.0 });
            }
            totals.add_batch(&bt);
            batches.push(BatchSummary::of(b, &bt));
        }
        // Photon-number pdf of the "source": the blue band.
        let src = SyntheticLed {
            blue_fraction: 1.0,
            ..self.clone()
        }
        .expected_spectrum_per_bin();
        Tally {
            header: TallyHeader {
                scene_hash: [7; 32],
                scene_name: "synthetic-led".into(),
                seed: self.seed,
                mode: tally::Mode::Mono,
                batch_photons: self.batch_photons,
                grid_nm: grid,
                layout,
                power_in_w: self.power_in_w,
                source_photon_pdf: src,
                volume_fraction: self.volume_fraction,
                producer: format!("analyze-synthetic {}", env!("CARGO_PKG_VERSION")),
            },
            totals,
            batches,
            sections: Default::default(),
        }
    }
}

/// The error function: Maclaurin series for |x| < 2.5, the continued
/// fraction of erfc beyond (both to ~1e-14), ±1 past |x| = 6.
fn erf(x: f64) -> f64 {
    if x.abs() > 6.0 {
        return x.signum();
    }
    if x.abs() < 2.5 {
        // Maclaurin series.
        let mut sum = x;
        let mut term = x;
        let x2 = x * x;
        for n in 1..200 {
            term *= -x2 / n as f64;
            let t = term / (2 * n + 1) as f64;
            sum += t;
            if t.abs() < 1e-17 * sum.abs() {
                break;
            }
        }
        return sum * 2.0 / std::f64::consts::PI.sqrt();
    }
    // Continued fraction for erfc (Lentz), x ≥ 2.5.
    let ax = x.abs();
    let mut f = 0.0;
    for k in (1..60).rev() {
        f = (k as f64 / 2.0) / (ax + f);
    }
    let erfc = (-ax * ax).exp() / std::f64::consts::PI.sqrt() / (ax + f);
    x.signum() * (1.0 - erfc)
}
