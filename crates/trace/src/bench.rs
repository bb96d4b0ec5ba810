//! Speed and efficiency benchmarks of the transport (run on demand by
//! `stokes bench`, never by tests' timing):
//! (a) the speed limit — a bare random walk (xoshiro, exponential flight,
//! HG turn; no geometry, no tallies); (b) the transport kernel in an
//! unbounded medium; (c) a white-LED-like reference scene in both modes.
//! Each timed run returns its [`Tally`], so the caller can estimate what the
//! time bought: `stokes bench` takes the central-zone d and its standard
//! error from `analyze` (the estimator of every reported error), and the
//! efficiency 1/(Var(d) × time) from those — this crate computes no
//! statistics.

use std::time::Instant;

use geometry::DVec3;
use medium::{ComponentOptics, Extinction, Fluorescence, OpticalData, PhaseFunction};
use spectra::WavelengthGrid;

use crate::cap::CapGeometry;
use crate::kernels::deflect;
use crate::rng::Rng;
use crate::setup::{DieModel, Emission, SourceModel, SourceShape, TransportSetup};
use crate::tally::{BatchTally, EventKind, Tally, TallyError, TallyHeader, TallyLayout};
use crate::transport::Transport;
use crate::Mode;

/// What one timed run did.
#[derive(Debug, Clone)]
pub struct Throughput {
    /// Photons traced.
    pub photons: u64,
    /// Collision events (scatter + fluoresce; the bare walk: its turns).
    pub events: u64,
    /// Wall-clock time of the run, s.
    pub seconds: f64,
}

impl Throughput {
    /// Photons traced per second of wall-clock time.
    pub fn photons_per_s(&self) -> f64 {
        self.photons as f64 / self.seconds
    }
    /// Collision events per second of wall-clock time.
    pub fn events_per_s(&self) -> f64 {
        self.events as f64 / self.seconds
    }
}

/// (a) The bare random walk: `events` HG turns of one photon stream with
/// exponential flights of μ_s = 25/mm, g = 0.87. Returns the timing and a
/// checksum (the final position) so the loop cannot be optimised away.
pub fn bare_random_walk(events: u64, seed: u64) -> (Throughput, DVec3) {
    let mut rng = Rng::for_batch(seed, 0);
    let (mu_s, g) = (25.0f64, 0.87f64);
    let inv_mu = 1.0 / mu_s;
    let (g2, inv_2g) = (g * g, 1.0 / (2.0 * g));
    let mut pos = DVec3::ZERO;
    let mut dir = DVec3::Z;
    let start = Instant::now();
    for _ in 0..events {
        let s = -rng.uniform_open0().ln() * inv_mu;
        pos += s * dir;
        let q = (1.0 - g2) / (1.0 - g + 2.0 * g * rng.uniform());
        let cos = ((1.0 + g2 - q * q) * inv_2g).clamp(-1.0, 1.0);
        dir = deflect(dir, cos, &mut rng);
    }
    let seconds = start.elapsed().as_secs_f64();
    (
        Throughput {
            photons: 0,
            events,
            seconds,
        },
        std::hint::black_box(pos),
    )
}

/// The reference grid, 380–780 nm in 5 nm steps.
pub fn reference_grid() -> WavelengthGrid {
    WavelengthGrid::uniform(380.0, 780.0, 5.0).expect("valid grid")
}

fn gaussian_photon_pdf(g: &WavelengthGrid, peak_nm: f64, fwhm_nm: f64) -> Vec<f64> {
    let sigma = fwhm_nm / 2.354_820_045;
    let v: Vec<f64> = g
        .centers_nm()
        .iter()
        .zip(g.bin_widths_nm())
        .map(|(l, w)| (-(l - peak_nm).powi(2) / (2.0 * sigma * sigma)).exp() * w)
        .collect();
    let s: f64 = v.iter().sum();
    v.into_iter().map(|x| x / s).collect()
}

/// Optics of the built-in reference-like cap at volume fraction `f`: bulk HG
/// g = 0.87, μ_s = 25/mm · f/0.12, a Ce:YAG-like absorption band (Gaussian,
/// 455 nm, FWHM 60 nm, zero outside 380–540 nm, peak 3/mm · f/0.12) that
/// re-emits with the physics §3 Gaussian-shift EEM (QY 1), binder n = 1.5.
pub fn reference_like_optics(f: f64) -> OpticalData {
    let g = reference_grid();
    let n = g.len();
    let c = g.centers_nm().to_vec();
    let w = g.bin_widths_nm();
    let scale = f / 0.12;
    let sig_a = 60.0 / 2.354_820_045;
    let mu_a: Vec<f64> = c
        .iter()
        .map(|&l| {
            if (380.0..=540.0).contains(&l) {
                3.0 * scale * (-(l - 455.0).powi(2) / (2.0 * sig_a * sig_a)).exp()
            } else {
                0.0
            }
        })
        .collect();
    let mut e = vec![0.0; n * n];
    for k in 0..n {
        if mu_a[k] <= 0.0 {
            continue;
        }
        let (mu, s) = (545.0 + 0.5 * (c[k] - 400.0), 45.0 + 0.25 * (c[k] - 400.0));
        let row = &mut e[k * n..(k + 1) * n];
        for m in k..n {
            row[m] = (-(c[m] - mu).powi(2) / (2.0 * s * s)).exp() * w[m];
        }
        let sum: f64 = row.iter().sum();
        row.iter_mut().for_each(|x| *x /= sum);
    }
    OpticalData {
        source_photon_pdf: gaussian_photon_pdf(&g, 450.0, 20.0),
        source_mean_photon_energy_j: 4.41e-19,
        die_reflectance: vec![0.6; n],
        substrate_reflectance: None,
        cap_index: vec![1.5; n],
        cap_absorption_per_mm: vec![0.0; n],
        components: vec![ComponentOptics {
            label: "bulk #1 (reference-like)".into(),
            extinction: Extinction::Bulk {
                mu_s_per_mm: vec![25.0 * scale; n],
                mu_a_per_mm: mu_a,
            },
            phase: vec![PhaseFunction::HenyeyGreenstein { g: 0.87 }; n],
            fluorescence: Some(Fluorescence {
                quantum_yield: vec![1.0; n],
                emission_pdf: e,
            }),
        }],
        grid: g,
    }
}

fn layout(n: usize) -> TallyLayout {
    TallyLayout {
        n_bins: n,
        pixels: 128,
        angle_bins: 18,
        central_zone_mm: [1.0, 1.0],
        image_half_extent_mm: [1.25, 1.25],
    }
}

/// The built-in reference-like scene (physics §3 geometry: 1 × 1 mm Lambertian
/// die of reflectance 0.6, 5 µm gap, cylinder r = 1.25 mm, h = 0.25 mm).
pub fn reference_like_setup(f: f64) -> TransportSetup {
    let optics = reference_like_optics(f);
    let n = optics.grid.len();
    TransportSetup {
        optics,
        source: SourceModel {
            shape: SourceShape::Square {
                width_mm: 1.0,
                depth_mm: 1.0,
            },
            emission: Emission::Lambertian,
            power_w: 1.0,
            faces: crate::setup::EmissionFaces::TOP,
        },
        cap: CapGeometry::Cylinder {
            radius_mm: 1.25,
            z_bottom_mm: 0.005,
            z_top_mm: 0.255,
        },
        die: Some(DieModel {
            size_mm: [1.0, 1.0],
            thickness_mm: 0.0,
        }),
        reflector: None,
        tally_layout: layout(n),
        max_events: 1_000_000,
    }
}

/// (b) The same medium filling all space, with binder absorption 0.25/mm
/// added so walks end (≈ 100 collisions each); photons start at the origin.
pub fn infinite_medium_setup() -> TransportSetup {
    let mut s = reference_like_setup(0.12);
    let n = s.optics.grid.len();
    s.optics.cap_absorption_per_mm = vec![0.25; n];
    s.cap = CapGeometry::Unbounded;
    s.source.shape = SourceShape::Point;
    s.die = None;
    s
}

/// The header of a benchmark tally of `t` in `mode`: batches of
/// `per_batch` photons from `seed`, the transport's grid, layout and source
/// (no scene file, so no scene hash).
pub fn bench_header(t: &Transport, mode: Mode, seed: u64, per_batch: u64) -> TallyHeader {
    let optics = t.optics();
    TallyHeader {
        scene_hash: [0; 32],
        scene_name: "stokes bench".into(),
        seed,
        mode,
        batch_photons: per_batch,
        grid_nm: optics.grid.centers_nm().to_vec(),
        layout: t.tally_layout().clone(),
        power_in_w: t.source_model().power_w,
        source_photon_pdf: optics.source_photon_pdf.clone(),
        volume_fraction: None,
        producer: format!("stokes {} bench", env!("CARGO_PKG_VERSION")),
    }
}

/// Traces batches 0 … `batches`−1 of `header` (its mode, seed and batch
/// size) on one thread into one reused batch tally, cleared per batch as
/// the runner does. Only the tracing is timed; each batch is then added to
/// the returned tally (outside the clock).
pub fn timed_batches(
    t: &Transport,
    header: TallyHeader,
    batches: u64,
) -> Result<(Throughput, Tally), TallyError> {
    let (mode, seed, per_batch) = (header.mode, header.seed, header.batch_photons);
    let mut out = BatchTally::new(t.tally_layout().clone());
    let mut tally = Tally::new(header);
    let mut events = 0;
    let mut seconds = 0.0;
    for b in 0..batches {
        let start = Instant::now();
        out.clear();
        t.trace_batch(mode, &mut Rng::for_batch(seed, b), per_batch, &mut out);
        seconds += start.elapsed().as_secs_f64();
        events +=
            out.events[EventKind::Scatter as usize] + out.events[EventKind::Fluoresce as usize];
        tally.add_batch(b, &out)?;
    }
    Ok((
        Throughput {
            photons: batches * per_batch,
            events,
            seconds,
        },
        tally,
    ))
}

/// [`timed_batches`] into `tally` (which may hold optional sections, e.g. a
/// far-field), with the clock also on adding each batch into the tally:
/// the cost of a section is paid in both places.
pub fn timed_batches_into(
    t: &Transport,
    mut tally: Tally,
    batches: u64,
) -> Result<(Throughput, Tally), TallyError> {
    let h = &tally.header;
    let (mode, seed, per_batch) = (h.mode, h.seed, h.batch_photons);
    let mut out = BatchTally::for_tally(&tally);
    let mut events = 0;
    let mut seconds = 0.0;
    for b in 0..batches {
        let start = Instant::now();
        out.clear();
        t.trace_batch(mode, &mut Rng::for_batch(seed, b), per_batch, &mut out);
        tally.add_batch(b, &out)?;
        seconds += start.elapsed().as_secs_f64();
        events +=
            out.events[EventKind::Scatter as usize] + out.events[EventKind::Fluoresce as usize];
    }
    Ok((
        Throughput {
            photons: batches * per_batch,
            events,
            seconds,
        },
        tally,
    ))
}
