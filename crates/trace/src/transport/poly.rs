//! The poly carrier (module doc of [`super`], "poly", physics §2.3): a
//! packet of photon number 1 with an unnormalised spectrum, moved by
//! spectral tracking through the majorant μ̄, surviving real collisions and
//! reflectors by roulette, its spectrum updated by the one fused pass
//! ([`super::spectral_pass`]).

use geometry::DVec3;

use crate::kernels::{deflect, isotropic_direction};
use crate::rng::Rng;
use crate::tally::{BatchTally, Bucket, Carried, EventKind};

use super::walk::{Carrier, Collision, Reflector};
use super::Transport;

const INV_4PI: f64 = 1.0 / (4.0 * std::f64::consts::PI);

/// A poly packet: its spectrum and scratch space (allocated once per
/// `trace_batch` call and reused for every packet of the batch).
pub(super) struct Packet {
    pub(super) w: Vec<f64>,
    lobe: Vec<f64>,
    tmp: Vec<f64>,
    pub(super) s: f64,
    pub(super) t: f64,
    pub(super) a: f64,
    pub(super) b: f64,
    /// The only non-empty bin after a dispersive collapse.
    one_hot: Option<usize>,
}

impl Packet {
    /// An empty packet of `np` (padded) bins.
    pub(super) fn new(np: usize) -> Self {
        Packet {
            w: vec![0.0; np],
            lobe: vec![0.0; np],
            tmp: vec![0.0; np],
            s: 0.0,
            t: 0.0,
            a: 0.0,
            b: 0.0,
            one_hot: None,
        }
    }
}

impl Carrier for Packet {
    #[inline(always)]
    fn flight_coefficient(&self, tr: &Transport) -> f64 {
        tr.mu_bar
    }

    #[inline(always)]
    fn index(&mut self, tr: &Transport, rng: &mut Rng) -> f64 {
        tr.poly_index(self, rng)
    }

    #[inline(always)]
    fn survives(&mut self, tr: &Transport, reflector: Reflector, rng: &mut Rng) -> bool {
        match (reflector, &tr.substrate) {
            (Reflector::Substrate, Some(sub)) => {
                tr.poly_reflector(self, sub, tr.substrate_uniform, rng)
            }
            (Reflector::Wall, _) => match &tr.wall {
                Some(w) => tr.poly_reflector(self, &w.refl, w.refl_uniform, rng),
                None => false,
            },
            _ => tr.poly_reflector(self, &tr.die_refl, tr.die_uniform, rng),
        }
    }

    #[inline(always)]
    fn collide(
        &mut self,
        tr: &Transport,
        dir: DVec3,
        rng: &mut Rng,
        out: &mut BatchTally,
    ) -> Collision {
        // 1. real with probability T/S, else null (reweight).
        if rng.uniform() * self.s < self.t {
            match tr.poly_real_collision(self, dir, rng, out) {
                Some(d) => Collision::Deflected(d),
                None => Collision::Ended(Bucket::AbsorbedMedium),
            }
        } else {
            tr.fused_update(self, &tr.one_minus_t, 1.0, &tr.zeros, 0.0);
            Collision::Null
        }
    }

    #[inline(always)]
    fn carried(&self, tr: &Transport) -> Carried<'_> {
        Carried::Spectrum {
            spectrum: &self.w[..tr.n],
            weight: 1.0 / self.s,
        }
    }
}

impl Transport {
    /// The packets of one batch, one after the other, in one scratch packet.
    pub(super) fn trace_poly_batch(&self, rng: &mut Rng, photons: u64, out: &mut BatchTally) {
        let mut p = Packet::new(self.np);
        for _ in 0..photons {
            let (pos, dir) = self.source.sample_start(rng);
            self.start_packet(&mut p);
            self.walk(&mut p, pos, dir, rng, out);
        }
    }

    /// Resets a packet to the source spectrum.
    #[inline]
    fn start_packet(&self, p: &mut Packet) {
        p.w[..self.n].copy_from_slice(self.source.photon_pdf());
        p.one_hot = None;
        (p.s, p.t, p.a, p.b) = self.source_sums;
    }

    /// Draws bin k ∝ w_k · x_k where Σ_k w_k x_k = total: a scan in chunks
    /// of four bins (one dependent add per chunk), resolved inside the chunk
    /// where the running sum passes u · total. Rounding can leave the target
    /// unreached: then the last bin with w_k x_k > 0 is taken.
    #[inline]
    pub(super) fn pick_bin(w: &[f64], x: &[f64], total: f64, u: f64) -> usize {
        let target = u * total;
        let n = w.len().min(x.len());
        let n4 = n / 4 * 4;
        let mut acc = 0.0;
        let mut i = 0;
        while i < n4 {
            let v = [
                w[i] * x[i],
                w[i + 1] * x[i + 1],
                w[i + 2] * x[i + 2],
                w[i + 3] * x[i + 3],
            ];
            let c = (v[0] + v[1]) + (v[2] + v[3]);
            if acc + c > target {
                let mut a = acc;
                for (j, vj) in v.iter().enumerate() {
                    a += vj;
                    if a > target && *vj > 0.0 {
                        return i + j;
                    }
                }
            }
            acc += c;
            i += 4;
        }
        for k in n4..n {
            let v = w[k] * x[k];
            acc += v;
            if acc > target && v > 0.0 {
                return k;
            }
        }
        (0..n).rev().find(|&k| w[k] * x[k] > 0.0).unwrap_or(0)
    }

    /// Draws component c ∝ x[c * n + k] among the components.
    #[inline]
    fn pick_component(&self, x: &[f64], k: usize, u: f64) -> usize {
        if self.n_comp == 1 {
            return 0;
        }
        let n = self.n;
        let total: f64 = (0..self.n_comp).map(|c| x[c * n + k]).sum();
        let target = u * total;
        let mut acc = 0.0;
        let mut last = 0;
        for c in 0..self.n_comp {
            let v = x[c * n + k];
            if v > 0.0 {
                acc += v;
                last = c;
                if acc > target {
                    return c;
                }
            }
        }
        last
    }

    /// The binder index the packet sees; at a dispersive interface the packet
    /// first collapses to one bin drawn ∝ w.
    #[inline]
    fn poly_index(&self, p: &mut Packet, rng: &mut Rng) -> f64 {
        if !self.dispersive {
            return self.cap_index[0];
        }
        let j = match p.one_hot {
            Some(j) => j,
            None => {
                let j = Self::pick_bin(&p.w, &self.ones, p.s, rng.uniform());
                p.w.fill(0.0);
                p.w[j] = 1.0;
                p.one_hot = Some(j);
                (p.s, p.t, p.a, p.b) = (1.0, self.t_k[j], self.s_k[j], self.f_k[j]);
                j
            }
        };
        self.cap_index[j]
    }

    /// Real collision of a poly packet at a tentative collision already
    /// accepted as real: roulette, direction, new spectrum (physics §2.3 2–5).
    /// Returns the new direction, or None if the packet was absorbed.
    #[inline]
    fn poly_real_collision(
        &self,
        p: &mut Packet,
        dir: DVec3,
        rng: &mut Rng,
        out: &mut BatchTally,
    ) -> Option<DVec3> {
        let n = self.n;
        let (a, b) = (p.a, p.b);
        // 2. survival (A + B)/T by roulette.
        if rng.uniform() * p.t >= a + b {
            return None;
        }
        // 4 (draw first). The excitation row kk ∝ w_k f_k and its component.
        let (fc, kk) = match (b > 0.0, self.fixed_row) {
            (false, _) => (0, 0),
            // Every excitation row is the same (Kasha): no draw needed.
            (true, Some(row)) => row,
            (true, None) => {
                let kk = Self::pick_bin(&p.w, &self.f_k, b, rng.uniform());
                (self.pick_component(&self.f_ck, kk, rng.uniform()), kk)
            }
        };
        // 3. direction from the mixture of lobes.
        let new_dir = if rng.uniform() * (a + b) < b {
            out.count_event(EventKind::Fluoresce);
            isotropic_direction(rng)
        } else {
            out.count_event(EventKind::Scatter);
            let (c, k) = if self.shared_phase {
                // One component, one phase function for all bins: the bin
                // drawn would not change the direction.
                (0, 0)
            } else {
                let k = Self::pick_bin(&p.w, &self.s_k, a, rng.uniform());
                (self.pick_component(&self.s_ck, k, rng.uniform()), k)
            };
            let cos = match self.banks[c].sample_cos_theta(k, rng) {
                Some(cos) => cos,
                None => self.poly_phases[c * n + k].sample_cos_theta(rng.uniform()),
            };
            deflect(dir, cos, rng)
        };
        let cos = dir.dot(new_dir).clamp(-1.0, 1.0);
        // 4. w'_m = w_m Σ_c s_cm p_cm(cos) + B E(m|kk)/4π, fused with the sums.
        let bq = b * INV_4PI;
        let shared = if self.n_comp == 1 {
            self.banks[0].shared_value(cos)
        } else {
            None
        };
        let e: &[f64] = if b > 0.0 {
            p.one_hot = None;
            let np = self.np;
            &self.fluor[fc]
                .as_ref()
                .expect("f > 0 only for fluorescing components")
                .emission_pad[kk * np..(kk + 1) * np]
        } else {
            &self.zeros
        };
        match shared {
            // One phase value for all bins: lobe_m = s_m · p.
            Some(pv) => self.fused_update(p, &self.s_k, pv, e, bq),
            None => {
                let mut lobe = std::mem::take(&mut p.lobe);
                lobe.fill(0.0);
                for c in 0..self.n_comp {
                    self.banks[c].eval_all(cos, &mut p.tmp[..n]);
                    let s_c = &self.s_ck[c * n..(c + 1) * n];
                    for m in 0..n {
                        lobe[m] += s_c[m] * p.tmp[m];
                    }
                }
                self.fused_update(p, &lobe, 1.0, e, bq);
                p.lobe = lobe;
            }
        }
        if p.s.is_nan() || p.s <= 0.0 {
            // Every bin's lobe vanished at s' (a phase table with exact zeros):
            // the sampled direction has density zero, which happens with
            // probability zero; count it as a loss rather than divide by 0.
            return None;
        }
        Some(new_dir)
    }

    /// A poly packet hits a Lambertian reflector of per-bin reflectance
    /// `refl` (uniform value `uniform`): survives with Σ w R / S by roulette.
    #[inline]
    fn poly_reflector(
        &self,
        p: &mut Packet,
        refl: &[f64],
        uniform: Option<f64>,
        rng: &mut Rng,
    ) -> bool {
        match uniform {
            Some(r) => rng.uniform() < r,
            None => {
                let s0 = p.s;
                self.fused_update(p, refl, 1.0, &self.zeros, 0.0);
                rng.uniform() * s0 < p.s
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Drawing a bin ∝ w_k x_k: chi-square over the bins.
    #[test]
    fn pick_bin_follows_its_weights() {
        let n = 13;
        let w: Vec<f64> = (0..n)
            .map(|k| if k == 4 { 0.0 } else { 1.0 + k as f64 })
            .collect();
        let x: Vec<f64> = (0..n).map(|k| 0.5 + (k % 3) as f64).collect();
        let total: f64 = w.iter().zip(&x).map(|(a, b)| a * b).sum();
        let mut rng = Rng::for_batch(12, 0);
        let m = 200_000;
        let p: Vec<f64> = (0..n).map(|k| w[k] * x[k] / total).collect();
        let out =
            testkit::chi2_discrete(|| Transport::pick_bin(&w, &x, total, rng.uniform()), &p, m);
        // An empty bin drawn would make the statistic infinite.
        out.assert_passes("pick_bin ∝ w x", 1e-4);
        assert_eq!(Transport::pick_bin(&w, &x, total, 0.999_999_999_999), n - 1);
    }
}
