//! Shared support of the transport tests: hand-built optical data (grids,
//! bulk components, a Gaussian absorption band and the physics §3 EEM), batch
//! runs and batch-means statistics.
#![allow(dead_code)]

use medium::{ComponentOptics, Extinction, Fluorescence, OpticalData, PhaseFunction};
use spectra::WavelengthGrid;
use trace::cap::CapGeometry;
use trace::rng::Rng;
use trace::setup::{DieModel, Emission, SourceModel, SourceShape, TransportSetup};
use trace::tally::{BatchTally, Bucket, TallyLayout};
use trace::transport::Transport;
use trace::Mode;

pub const GAP_MM: f64 = 0.005;

/// The reference grid: 380–780 nm in 5 nm steps (81 bins).
pub fn grid() -> WavelengthGrid {
    WavelengthGrid::uniform(380.0, 780.0, 5.0).unwrap()
}

pub fn layout(n_bins: usize, half_extent_mm: f64) -> TallyLayout {
    TallyLayout {
        n_bins,
        pixels: 8,
        angle_bins: 18,
        central_zone_mm: [1.0, 1.0],
        image_half_extent_mm: [half_extent_mm, half_extent_mm],
    }
}

/// Photon pdf of a Gaussian line (peak, FWHM) on the grid, summing to 1.
pub fn gaussian_pdf(g: &WavelengthGrid, peak_nm: f64, fwhm_nm: f64) -> Vec<f64> {
    let sigma = fwhm_nm / 2.354_820_045;
    let w = g.bin_widths_nm();
    let v: Vec<f64> = g
        .centers_nm()
        .iter()
        .zip(&w)
        .map(|(l, dw)| (-(l - peak_nm).powi(2) / (2.0 * sigma * sigma)).exp() * dw)
        .collect();
    let s: f64 = v.iter().sum();
    v.into_iter().map(|x| x / s).collect()
}

/// A bulk component (constant coefficients in every bin).
pub fn bulk(
    n: usize,
    mu_s: Vec<f64>,
    mu_a: Vec<f64>,
    phase: Vec<PhaseFunction>,
    fl: Option<Fluorescence>,
) -> ComponentOptics {
    assert!(mu_s.len() == n && mu_a.len() == n && phase.len() == n);
    ComponentOptics {
        label: "bulk #1".into(),
        extinction: Extinction::Bulk {
            mu_s_per_mm: mu_s,
            mu_a_per_mm: mu_a,
        },
        phase,
        fluorescence: fl,
    }
}

/// Optical data with grey (wavelength-independent) everything.
pub fn grey_optics(index: f64, mu_s: f64, mu_a: f64, g: f64, die_reflectance: f64) -> OpticalData {
    let gr = grid();
    let n = gr.len();
    let comps = if mu_s > 0.0 || mu_a > 0.0 {
        vec![bulk(
            n,
            vec![mu_s; n],
            vec![mu_a; n],
            vec![PhaseFunction::HenyeyGreenstein { g }; n],
            None,
        )]
    } else {
        vec![]
    };
    OpticalData {
        source_photon_pdf: gaussian_pdf(&gr, 450.0, 20.0),
        source_mean_photon_energy_j: 4.4e-19,
        die_reflectance: vec![die_reflectance; n],
        substrate_reflectance: None,
        cap_index: vec![index; n],
        cap_absorption_per_mm: vec![0.0; n],
        components: comps,
        grid: gr,
    }
}

/// The Ce:YAG-like absorption band of physics §3 as a coefficient: Gaussian in λ
/// (centre 455 nm, FWHM 60 nm), zero outside 380–540 nm, peak `peak_per_mm`.
pub fn absorption_band(g: &WavelengthGrid, peak_per_mm: f64) -> Vec<f64> {
    let sigma = 60.0 / 2.354_820_045;
    g.centers_nm()
        .iter()
        .map(|&l| {
            if (380.0..=540.0).contains(&l) {
                peak_per_mm * (-(l - 455.0).powi(2) / (2.0 * sigma * sigma)).exp()
            } else {
                0.0
            }
        })
        .collect()
}

/// The physics §3 EEM: for excitation λx a Gaussian of centre 545 + 0.5 (λx − 400)
/// and σ 45 + 0.25 (λx − 400) nm, truncated below λx, photon yield 1.
/// Rows of bins that do not absorb are empty. QY = 1.
pub fn spec_eem(g: &WavelengthGrid, absorbs: &[f64]) -> Fluorescence {
    let n = g.len();
    let c = g.centers_nm();
    let w = g.bin_widths_nm();
    let mut e = vec![0.0; n * n];
    for k in 0..n {
        if absorbs[k] <= 0.0 {
            continue;
        }
        let lx = c[k];
        let mu = 545.0 + 0.5 * (lx - 400.0);
        let s = 45.0 + 0.25 * (lx - 400.0);
        let row = &mut e[k * n..(k + 1) * n];
        for m in 0..n {
            if c[m] >= lx {
                row[m] = (-(c[m] - mu).powi(2) / (2.0 * s * s)).exp() * w[m];
            }
        }
        let sum: f64 = row.iter().sum();
        row.iter_mut().for_each(|x| *x /= sum);
    }
    Fluorescence {
        quantum_yield: vec![1.0; n],
        emission_pdf: e,
    }
}

/// A source on the die top.
pub fn source(shape: SourceShape, emission: Emission) -> SourceModel {
    SourceModel {
        shape,
        emission,
        power_w: 1.0,
        faces: trace::setup::EmissionFaces::TOP,
    }
}

/// The 1 × 1 mm Lambertian square source of the tests.
pub fn lambertian_square() -> SourceModel {
    source(
        SourceShape::Square {
            width_mm: 1.0,
            depth_mm: 1.0,
        },
        Emission::Lambertian,
    )
}

pub fn setup(
    optics: OpticalData,
    src: SourceModel,
    cap: CapGeometry,
    die: Option<DieModel>,
    half_extent_mm: f64,
) -> TransportSetup {
    let n = optics.grid.len();
    TransportSetup {
        optics,
        source: src,
        cap,
        die,
        reflector: None,
        tally_layout: layout(n, half_extent_mm),
        max_events: 100_000,
    }
}

/// Runs `batches` batches of `per_batch` photons (seed, batch index streams)
/// and returns every batch's tally; asserts the books balance in each. The
/// seed is shifted by `STOKES_TEST_SEED_OFFSET` (`testkit::seed`), so
/// `make test-seeds` reruns every statistical transport test on other
/// random streams.
pub fn run_batches(
    t: &Transport,
    mode: Mode,
    seed: u64,
    batches: u64,
    per_batch: u64,
) -> Vec<BatchTally> {
    (0..batches)
        .map(|b| {
            let mut out = BatchTally::new(t.tally_layout().clone());
            let mut rng = Rng::for_batch(testkit::seed(seed), b);
            t.trace_batch(mode, &mut rng, per_batch, &mut out);
            assert_eq!(out.photons, per_batch);
            assert_eq!(
                out.buckets.iter().sum::<u64>(),
                per_batch,
                "buckets must sum to the photon count: {:?}",
                out.buckets
            );
            out
        })
        .collect()
}

/// Fraction of photons in a bucket over all batches.
pub fn fraction(ts: &[BatchTally], b: Bucket) -> f64 {
    let n: u64 = ts.iter().map(|t| t.photons).sum();
    ts.iter().map(|t| t.buckets[b as usize]).sum::<u64>() as f64 / n as f64
}

/// Binomial standard error of a fraction p over n trials.
pub fn binomial_sigma(p: f64, n: u64) -> f64 {
    (p * (1.0 - p) / n as f64).sqrt()
}

/// Mean and standard error of the mean of per-batch values (batch means).
pub fn batch_mean(values: &[f64]) -> (f64, f64) {
    let m = values.len() as f64;
    let mean = values.iter().sum::<f64>() / m;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (m - 1.0);
    (mean, (var / m).sqrt())
}

/// Sums a per-bin spectrum into bands of `width` bins.
pub fn bands(spectrum: &[f64], width: usize) -> Vec<f64> {
    spectrum.chunks(width).map(|c| c.iter().sum()).collect()
}
