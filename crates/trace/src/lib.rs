//! # trace — spectral Monte Carlo photon transport
//!
//! Two transport modes over the same physics (physics §2.3): `poly`, packets that
//! carry a whole spectrum (the paper's method), and `mono`, analog photons of
//! one wavelength. Photons are traced in batches; each batch has its own
//! random stream derived from (seed, batch index) and accumulates a
//! [`tally::BatchTally`]; batches are added into a [`tally::Tally`] in fixed
//! point, so the result is bitwise identical whatever the thread count,
//! sharding or interruptions. The tally, its file and the atomic writer are
//! the `tally` crate's (re-exported here as [`tally`] and [`Mode`], so that
//! `crate::tally::BatchTally` reads as before); `analyze` uses that crate and
//! never this one.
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
//! - [`runner`]: batches over threads, checkpoints, the observer.
//! - [`scene_hash`], [`bench`]: the resolved-input hash; `stokes bench`'s
//!   timed batches.
//!
//! [`bench`]: mod@bench

#![warn(missing_docs)]

pub mod bench;
pub mod cap;
pub mod fresnel;
pub mod kernels;
pub mod rng;
pub mod runner;
pub mod scene_hash;
pub mod setup;
pub mod source;
pub mod transport;

pub use ::tally;
pub use ::tally::Mode;

/// Errors of the trace crate.
#[derive(Debug, thiserror::Error)]
pub enum TraceError {
    /// A scene the transport cannot trace (bad source, cap or optical data); the message says what.
    #[error("invalid trace setup: {0}")]
    InvalidSetup(String),
}
