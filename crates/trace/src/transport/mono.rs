//! The mono carrier (module doc of [`super`], "mono"): the analog photon of
//! one bin k, with every quantity of bin k, the bin changing only at a
//! re-emission. Its next collision is drawn ahead
//! ([`Transport::draw_mono_collision`]) so that the phase-table lookups
//! overlap the flight.

use geometry::DVec3;

use crate::kernels::{deflect, isotropic_direction, PendingDraw};
use crate::rng::Rng;
use crate::tally::reweight::{PhotonEnd, ReweightBatch};
use crate::tally::{BatchTally, Bucket, Carried, EventKind, ExitFace};

use super::walk::{Carrier, Collision, Reflector};
use super::{FluorBins, Transport};

/// A mono photon's bin and its pre-drawn next collision; with `REWEIGHT`,
/// also what reweighting needs of its path (docs/physics.md
/// "Reweighting"): its count of events of the scaled particle component
/// and its optical depth in that component. Without, those fields are
/// never touched (the hooks compile to nothing).
#[derive(Debug, Clone, Copy)]
struct MonoPhoton<const REWEIGHT: bool> {
    bin: usize,
    /// Scatterings and absorptions by the scaled component so far.
    particle_events: u32,
    /// Σ μ_t,p(bin) · length over the flights in the cap so far.
    particle_depth: f64,
    /// The outcome of its next real collision, drawn ahead
    /// ([`Transport::draw_mono_collision`]): valid until the bin changes.
    next: MonoCollision,
}

/// A mono photon's pre-drawn next collision ([`Transport::draw_mono_collision`]).
#[derive(Debug, Clone, Copy)]
struct MonoCollision {
    outcome: usize,
    /// For a scattering, its deflection angle, half drawn.
    angle: PendingDraw,
}

impl<const REWEIGHT: bool> Carrier for MonoPhoton<REWEIGHT> {
    #[inline(always)]
    fn flight_coefficient(&self, tr: &Transport) -> f64 {
        tr.mu_t[self.bin]
    }

    #[inline(always)]
    fn index(&mut self, tr: &Transport, _rng: &mut Rng) -> f64 {
        tr.cap_index[self.bin]
    }

    #[inline(always)]
    fn survives(&mut self, tr: &Transport, reflector: Reflector, rng: &mut Rng) -> bool {
        let refl = match reflector {
            Reflector::Die => tr.die_refl[self.bin],
            Reflector::Substrate => tr.substrate.as_ref().map_or(0.0, |r| r[self.bin]),
            Reflector::Wall => tr.wall.as_ref().map_or(0.0, |w| w.refl[self.bin]),
        };
        rng.uniform() < refl
    }

    #[inline(always)]
    fn collide(
        &mut self,
        tr: &Transport,
        dir: DVec3,
        rng: &mut Rng,
        out: &mut BatchTally,
    ) -> Collision {
        let bin = self.bin;
        let MonoCollision { outcome: j, angle } = self.next;
        if REWEIGHT {
            let c = tr.reweight.as_ref().map_or(usize::MAX, |r| r.component);
            if j == c || j == tr.n_comp + c {
                self.particle_events += 1;
            }
        }
        if j < tr.n_comp {
            let d = deflect(dir, tr.mono_phases.finish(&angle), rng);
            out.count_event(EventKind::Scatter);
            self.next = tr.draw_mono_collision(bin, rng);
            Collision::Deflected(d)
        } else if j < 2 * tr.n_comp {
            let c = j - tr.n_comp;
            match &tr.fluor[c] {
                Some(fb) if rng.uniform() < fb.qy[bin] => {
                    self.bin = sample_emission(fb, bin, rng);
                    let d = isotropic_direction(rng);
                    out.count_event(EventKind::Fluoresce);
                    self.next = tr.draw_mono_collision(self.bin, rng);
                    Collision::Deflected(d)
                }
                _ => Collision::Ended(Bucket::AbsorbedMedium),
            }
        } else {
            Collision::Ended(Bucket::AbsorbedMedium)
        }
    }

    #[inline(always)]
    fn carried(&self, _tr: &Transport) -> Carried<'_> {
        Carried::Bin {
            bin: self.bin,
            weight: 1.0,
        }
    }

    #[inline(always)]
    fn left_top(&self, out: &BatchTally, point: DVec3) {
        out.prefetch_top_exit(point, self.bin);
    }

    #[inline(always)]
    fn flew(&mut self, tr: &Transport, length_mm: f64) {
        if REWEIGHT {
            if let Some(r) = &tr.reweight {
                self.particle_depth += r.mu_t_particle[self.bin] * length_mm;
            }
        }
    }

    #[inline(always)]
    fn ended(&self, out: &mut BatchTally, end: PhotonEnd) {
        if REWEIGHT {
            if let Some(r) = out.sections.reweight.as_mut() {
                r.record(self.particle_events, self.particle_depth, end);
            }
        }
    }

    #[inline(always)]
    fn escaped(&self, out: &mut BatchTally, face: ExitFace, top_exit: DVec3, direction: DVec3) {
        if REWEIGHT {
            let end = PhotonEnd::Escaped {
                face,
                in_center: out.in_center(face, top_exit),
                bin: self.bin,
                direction_z: direction.z,
            };
            self.ended(out, end);
        }
    }
}

/// Samples the new bin of a mono re-emission after absorption in bin k.
#[inline]
fn sample_emission(fb: &FluorBins, k: usize, rng: &mut Rng) -> usize {
    fb.emission_rows[k].draw(rng)
}

impl Transport {
    /// The mono photons of one batch, one after the other. (Tracing a few
    /// side by side, so that one photon's lookups overlap another's
    /// arithmetic, was measured slower: the lost branch prediction costs
    /// more than the overlap gains.)
    pub(super) fn trace_mono_batch(&self, rng: &mut Rng, photons: u64, out: &mut BatchTally) {
        match &self.reweight {
            None => self.trace_mono_photons::<false>(rng, photons, out),
            Some(r) => {
                let n = self.n;
                let part = out
                    .sections
                    .reweight
                    .get_or_insert_with(|| ReweightBatch::new(&r.scales, n, &r.parts));
                debug_assert!(part.scales == r.scales);
                self.trace_mono_photons::<true>(rng, photons, out)
            }
        }
    }

    /// [`Self::trace_mono_batch`] with or without the reweighting records.
    #[inline(always)]
    fn trace_mono_photons<const REWEIGHT: bool>(
        &self,
        rng: &mut Rng,
        photons: u64,
        out: &mut BatchTally,
    ) {
        for _ in 0..photons {
            let (pos, dir) = self.source.sample_start(rng);
            let bin = self.source.sample_bin(rng);
            let mut photon = MonoPhoton::<REWEIGHT> {
                bin,
                particle_events: 0,
                particle_depth: 0.0,
                next: self.draw_mono_collision(bin, rng),
            };
            self.walk(&mut photon, pos, dir, rng, out);
        }
    }

    /// The outcome of a mono photon's next real collision in bin `bin`:
    /// which entry of the bin's collision row (scatter by component c,
    /// absorption by component c, binder absorption) and, for a scatter, the
    /// deflection cos θ from that component's phase function.
    ///
    /// Drawn right after the previous collision (or the photon's start, or a
    /// re-emission), *before* the flight to the next one, so that the table
    /// lookups of a tabulated (Mie) phase function — cache misses in tables
    /// of thousands of nodes per bin — overlap the flight and the surface
    /// test instead of stalling the collision. Exact: the outcome depends
    /// only on the bin, its random numbers are used for nothing else, and
    /// interfaces do not change the bin; a re-emission draws a new one, and
    /// one left unused when the photon escapes is simply dropped.
    #[inline(always)]
    fn draw_mono_collision(&self, bin: usize, rng: &mut Rng) -> MonoCollision {
        let stride = 2 * self.n_comp + 1;
        let row = &self.mono_cdf[bin * stride..(bin + 1) * stride];
        let u = rng.uniform();
        let outcome = row.iter().position(|&c| u < c).unwrap_or(stride - 1);
        let angle = if outcome < self.n_comp {
            self.mono_phases.begin(outcome * self.n + bin, rng)
        } else {
            PendingDraw::NONE
        };
        MonoCollision { outcome, angle }
    }
}
