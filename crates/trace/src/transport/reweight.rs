//! Reweighting (perturbation Monte Carlo, docs/physics.md
//! "Reweighting"): what a mono photon needs to carry the weights
//! w(s) = s^{n_p} · exp(−(s − 1) · τ_p) of a grid of scale factors s of the
//! first particle component's volume fraction.
//!
//! The scaled component's coefficients are linear in its fraction
//! (μ = N σ, N = f / v̄), so scaling f by s scales its μ_s and μ_a by s in
//! every bin, and the ratio of a path's probability density at s·c₀ to
//! that at c₀ is s^{n_p} for its n_p events of that component (each
//! scattering or absorption density μ_c·…) times exp(−(s − 1) τ_p) for
//! its free flights (transmittance exp(−μ_t L) with τ_p = Σ μ_t,c L over
//! its flights in the cap, each in the photon's bin then). The choice of
//! the event's component, its phase function, the re-emission and
//! everything outside the cap do not depend on f. So the weighted
//! estimate is unbiased for every s (s = 0 too: only paths with no
//! particle event count, with weight e^{τ_p}).

use crate::TraceError;

use super::Transport;

/// The reweighting of a transport: which component is scaled, its
/// extinction per bin and the scale factors.
#[derive(Debug, Clone)]
pub(super) struct ReweightSetup {
    /// Index of the scaled component in the optical data.
    pub component: usize,
    /// μ_s + μ_a of that component per bin, 1/mm.
    pub mu_t_particle: Vec<f64>,
    pub scales: Vec<f64>,
    /// What the tallies keep beyond buckets and spectra (the mixture this
    /// run is an anchor of, the reflector's bucket, the far-field rings).
    pub parts: tally::reweight::ReweightParts,
}

impl Transport {
    /// The same transport, recording in every mono batch the reweighted
    /// tallies of `scales` (scale factors of the first `particles`
    /// component's volume fraction). Refused when there is no particle
    /// component, when its cross-sections hold a Percus–Yevick structure
    /// factor (not linear in the fraction), or for bad factors. Poly
    /// batches ignore it (the CLI refuses poly with reweighting). With
    /// `parts.mixture` the run is one of its anchors: each photon's
    /// weights are divided by the mixture's balance-heuristic denominator
    /// ([`tally::reweight`], module docs); `parts.reflector` must say
    /// whether the scene has a reflector cup (its bucket
    /// `absorbed.reflector` is then reweighted too), and `parts.rings`
    /// (the far-field's θ rings) must match the tally's far-field.
    pub fn with_reweight(
        mut self,
        scales: Vec<f64>,
        parts: tally::reweight::ReweightParts,
    ) -> Result<Self, TraceError> {
        tally::reweight::check_scales(&scales)
            .map_err(|e| TraceError::InvalidSetup(format!("reweighting: {e}")))?;
        parts
            .check(self.n)
            .map_err(|e| TraceError::InvalidSetup(format!("reweighting: {e}")))?;
        if parts.reflector != self.wall.is_some() {
            return Err(TraceError::InvalidSetup(format!(
                "reweighting {} the reflector's bucket and the scene {} a reflector cup",
                if parts.reflector {
                    "keeps"
                } else {
                    "does not keep"
                },
                if self.wall.is_some() { "has" } else { "has no" }
            )));
        }
        let (component, comp) = self
            .optics
            .components
            .iter()
            .enumerate()
            .find(|(_, c)| matches!(c.extinction, medium::Extinction::Particles { .. }))
            .ok_or_else(|| {
                TraceError::InvalidSetup(
                    "reweighting scales the first `particles` component, and the scene has none"
                        .into(),
                )
            })?;
        if let medium::Extinction::Particles {
            structure_factor_volume_fraction: Some(f0),
            ..
        } = comp.extinction
        {
            return Err(TraceError::InvalidSetup(format!(
                "reweighting needs optics linear in the volume fraction, and {} uses \
                 Percus–Yevick dependent scattering (its cross-sections hold the structure \
                 factor at f = {f0}): trace each concentration directly",
                comp.label
            )));
        }
        let mu_s = comp.extinction.mu_s_per_mm();
        let mu_a = comp.extinction.mu_a_per_mm();
        let mu_t_particle = mu_s.iter().zip(&mu_a).map(|(s, a)| s + a).collect();
        self.reweight = Some(ReweightSetup {
            component,
            mu_t_particle,
            scales,
            parts,
        });
        Ok(self)
    }

    /// The scale factors this transport reweights to, if any.
    pub fn reweight_scales(&self) -> Option<&[f64]> {
        self.reweight.as_ref().map(|r| r.scales.as_slice())
    }

    /// What this transport's reweighted tallies keep beyond buckets and spectra.
    pub fn reweight_parts(&self) -> Option<&tally::reweight::ReweightParts> {
        self.reweight.as_ref().map(|r| &r.parts)
    }
}
