//! Small sampling kernels of the transport's inner loop: directions
//! (isotropic, cosine, deflection by a phase function), the evaluation of
//! a component's phase function in every wavelength bin at once (what a poly
//! real collision needs, physics §2.3 step 4), and the phase and discrete
//! samplers of both modes.
//!
//! All samplers take their random numbers from [`Rng`](crate::rng::Rng)
//! and use no trigonometric calls: azimuths come from a rejection-sampled
//! point of the unit disk (cos φ = (a² − b²)/r², sin φ = 2ab/r²), which is
//! exact. Every table sampler inverts its linear pieces with the one
//! primitive [`medium::table::invert_linear_piece`].
//!
//! # Code map
//! - `directions`: [`uniform_azimuth`], [`isotropic_direction`],
//!   [`cosine_hemisphere_up`], [`orthonormal_basis`], [`deflect`].
//! - `phase_bank`: [`PhaseBank`], a component's phase function in all bins
//!   at once (poly), with its per-bin alias samplers.
//! - `guided`: [`Guide`], [`GuidedTable`] and [`FastPhase`], a phase
//!   function prepared for the inner loop.
//! - `phase_samplers`: [`PhaseSamplers`], mono's compact samplers of every
//!   (component, bin) slot, drawn in two halves ([`PendingDraw`]).
//! - `alias`: Walker alias tables ([`DiscreteAlias`], [`AliasSlot`]).

mod alias;
mod directions;
mod guided;
mod phase_bank;
mod phase_samplers;

pub use alias::{alias_slots, discrete_alias, draw_alias, AliasSlot, DiscreteAlias};
pub use directions::{
    cosine_hemisphere_about, cosine_hemisphere_up, deflect, isotropic_direction, orthonormal_basis,
    uniform_azimuth,
};
pub use guided::{FastPhase, Guide, GuidedTable, KeyMap};
pub use phase_bank::PhaseBank;
pub use phase_samplers::{PendingDraw, PhaseSamplers, SamplerError};
