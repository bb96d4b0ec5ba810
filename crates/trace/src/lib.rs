//! # trace — spectral Monte Carlo photon transport and the tally format
//!
//! Two transport modes over the same physics (physics §2.3): `poly`, packets that
//! carry a whole spectrum (the paper's method), and `mono`, analog photons of
//! one wavelength. Photons are traced in batches; each batch has its own
//! random stream derived from (seed, batch index) and accumulates a
//! [`tally::BatchTally`]; batches are added into a [`tally::Tally`] in fixed
//! point, so the result is bitwise identical whatever the thread count,
//! sharding or interruptions.
//!
//! Architecture invariant: `analyze` may use [`tally`] (the format) but not the
//! transport modules.
//!
//! # Code map
//! - [`transport`]: [`transport::Transport`], a scene prepared for tracing,
//!   and the one walk over the geometry that both modes share (submodules
//!   `walk`, `mono`, `poly`, `spectral_pass`, `prepare`).
//! - [`kernels`]: the inner loop's samplers: directions, phase banks,
//!   guided tables, mono's compact phase samplers, alias tables.
//! - [`cap`]: [`cap::CapGeometry`], the cap as the walk asks it (exit from
//!   inside, entry from outside).
//! - [`fresnel`]: the smooth dielectric interface.
//! - [`source`]: the emitter's position, direction and bin.
//! - [`rng`]: the per-batch random stream (xoshiro256++ seeded by SplitMix64).
//! - [`setup`]: what a transport is built from ([`setup::TransportSetup`]).
//! - [`tally`], [`tally_file`]: the tally and its file format.
//! - [`runner`]: batches over threads, checkpoints, the observer.
//! - [`scene_hash`], [`bench`]: the resolved-input hash; `stokes bench`.

pub mod rng;
pub mod setup;
pub mod tally;
pub mod transport;
pub mod tally_file;
pub mod runner;
pub mod scene_hash;
pub mod cap;
pub mod fresnel;
pub mod kernels;
pub mod source;
pub mod bench;

/// Errors of the trace crate.
#[derive(Debug, thiserror::Error)]
pub enum TraceError {
    #[error("invalid trace setup: {0}")]
    InvalidSetup(String),
}

/// Transport mode (physics §2.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Polychromatic packets (the paper's method).
    Poly,
    /// Single-wavelength analog photons.
    Mono,
}

impl Mode {
    /// The mode used when neither `--mode` nor `run.mode` says: the one the
    /// efficiency benchmark (`stokes bench SCENE`, 1 / (Var(d) × time) of the
    /// central-zone d on the reference scene) shows more efficient (physics §2.3).
    /// Measured 2026-12-15 on the 2-core machine (one thread, idle, 4·10⁵
    /// photons per mode in 200 batches): poly/mono = 0.40 on the calibrated
    /// white-LED scene — poly's Var(d) is ~3.7× lower but it takes ~9.5×
    /// longer — so mono. (0.57 the day before, with a slower mono.)
    pub const DEFAULT: Mode = Mode::Mono;

    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Poly => "poly",
            Mode::Mono => "mono",
        }
    }
}

impl std::str::FromStr for Mode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "poly" => Ok(Mode::Poly),
            "mono" => Ok(Mode::Mono),
            other => Err(format!("unknown mode `{other}`: use `poly` or `mono`")),
        }
    }
}
