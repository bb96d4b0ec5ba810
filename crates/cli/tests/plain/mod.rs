//! A second, deliberately plain photon transport: the independent check of
//! the engine (`trace::transport`) in a real scene.
//!
//! It shares nothing with the engine but the optical data of the
//! `.spectra` file as `stokes spectra` wrote it (coefficients as
//! per-particle cross-sections, the Mie tables, QY and emission rows, the
//! source, die and substrate spectra) and the scene's dimensions. Written
//! for reading, not speed, and differently from the engine on purpose:
//!
//! - geometry: the cylinder cap `r ≤ R, z0 ≤ z ≤ z1` over the floor z = 0
//!   (die rectangle, substrate elsewhere or nothing), solved in closed form
//!   here;
//! - Fresnel in the angle form of the Fresnel equations,
//!   R_s = sin²(θi − θt)/sin²(θi + θt), R_p = tan²(θi − θt)/tan²(θi + θt)
//!   (the engine uses the index form), reflect-or-refract with probability R;
//! - free paths −ln(1 − u)/μ_t, collisions chosen by a linear scan of
//!   μ_s,c, μ_a,c and the binder's μ_a (the engine: a cumulative row);
//! - phase functions: the Mie table's linear-in-cos θ density between nodes,
//!   its CDF integrated here by the trapezoid rule (not the table's `cdf`),
//!   inverted by bisection and the quadratic within the node interval (the
//!   engine: fixed-point cutpoint guides and a ramp mixture in mono, alias
//!   tables in poly);
//! - re-emission with probability QY(k), the bin by a linear scan of the
//!   emission row's CDF (the engine: alias tables), isotropic;
//! - Lambertian die and substrate, Lambertian square source, the tally by
//!   the last face left and the top-face exit point.
//!
//! Per batch it returns what the engine's tally keeps per batch: buckets,
//! face spectra and the central-zone spectrum.

#![allow(dead_code)]

pub mod engine;

use medium::{Extinction, OpticalData, PhaseFunction};
use testkit::SplitMix64;

/// A tabulated phase function, sampled by its own CDF.
#[derive(Clone)]
pub struct PlainPhase {
    mu: Vec<f64>,
    p: Vec<f64>,
    /// Cumulative probability at the nodes (trapezoid of the linear density).
    cdf: Vec<f64>,
}

impl PlainPhase {
    pub fn from_phase(ph: &PhaseFunction) -> Self {
        match ph {
            PhaseFunction::Tabulated(t) => Self::from_nodes(&t.cos_theta(), &t.pdf_values()),
            PhaseFunction::Isotropic => Self::from_nodes(&[-1.0, 1.0], &[1.0, 1.0]),
            PhaseFunction::HenyeyGreenstein { .. } => {
                panic!("the plain transport takes real (tabulated) phase functions")
            }
        }
    }

    /// A density linear in cos θ between the nodes `mu` (ascending, −1 … 1).
    pub fn from_nodes(mu: &[f64], p: &[f64]) -> Self {
        let mut cdf = vec![0.0; mu.len()];
        for i in 1..mu.len() {
            cdf[i] = cdf[i - 1] + 0.5 * (p[i] + p[i - 1]) * (mu[i] - mu[i - 1]);
        }
        let total = cdf[mu.len() - 1];
        cdf.iter_mut().for_each(|c| *c /= total);
        Self {
            mu: mu.to_vec(),
            p: p.to_vec(),
            cdf,
        }
    }

    pub fn sample_mu(&self, u: f64) -> f64 {
        // Bisection for the node interval [lo, lo + 1] holding u.
        let (mut lo, mut hi) = (0usize, self.mu.len() - 1);
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if self.cdf[mid] <= u {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let (m0, m1) = (self.mu[lo], self.mu[hi]);
        let (p0, p1) = (self.p[lo], self.p[hi]);
        let h = m1 - m0;
        let mass = self.cdf[hi] - self.cdf[lo];
        if mass <= 0.0 {
            return m0;
        }
        // Fraction of the interval's mass wanted: F(x) = (p0 x + ½ (p1 − p0) x²/h)
        // / (½ (p0 + p1) h) for x ∈ [0, h].
        let f = ((u - self.cdf[lo]) / mass).clamp(0.0, 1.0);
        let target = f * 0.5 * (p0 + p1) * h;
        let a = 0.5 * (p1 - p0) / h;
        let x = if a.abs() < 1e-12 * p0.max(p1) / h {
            target / p0
        } else {
            // a x² + p0 x − target = 0, the root in [0, h], in the form
            // without cancellation.
            2.0 * target / (p0 + (p0 * p0 + 4.0 * a * target).max(0.0).sqrt())
        };
        (m0 + x.clamp(0.0, h)).clamp(-1.0, 1.0)
    }
}

pub struct PlainComponent {
    mu_s: Vec<f64>,
    mu_a: Vec<f64>,
    phase: Vec<PlainPhase>,
    /// (QY per bin, emission CDF rows) of a fluorescing component.
    fluor: Option<(Vec<f64>, Vec<Vec<f64>>)>,
}

pub struct PlainScene {
    n: usize,
    source_cdf: Vec<f64>,
    source_half_mm: [f64; 2],
    die_half_mm: [f64; 2],
    die_r: Vec<f64>,
    sub_r: Option<Vec<f64>>,
    radius: f64,
    z0: f64,
    z1: f64,
    index: Vec<f64>,
    binder_mu_a: Vec<f64>,
    comps: Vec<PlainComponent>,
    zone_half_mm: [f64; 2],
}

/// The cylinder cap and the rest of the scene's dimensions.
pub struct PlainGeometry {
    pub source_size_mm: [f64; 2],
    pub die_size_mm: [f64; 2],
    pub radius_mm: f64,
    pub gap_mm: f64,
    pub height_mm: f64,
    pub central_zone_mm: [f64; 2],
    /// Volume fraction of every `particles` component.
    pub volume_fraction: f64,
}

fn cdf_of(w: &[f64]) -> Vec<f64> {
    let mut c = Vec::with_capacity(w.len());
    let mut acc = 0.0;
    for x in w {
        acc += x;
        c.push(acc);
    }
    let total = acc;
    if total > 0.0 {
        c.iter_mut().for_each(|x| *x /= total);
    }
    c
}

fn scan(cdf: &[f64], u: f64) -> usize {
    for (i, c) in cdf.iter().enumerate() {
        if u < *c {
            return i;
        }
    }
    cdf.len() - 1
}

impl PlainScene {
    /// Replaces component `c`'s scattering coefficient (1/mm, per bin) and
    /// phase functions (per bin): for optics computed by the test itself.
    pub fn set_scattering(&mut self, c: usize, mu_s_per_mm: Vec<f64>, phase: Vec<PlainPhase>) {
        assert_eq!(mu_s_per_mm.len(), self.n);
        assert_eq!(phase.len(), self.n);
        self.comps[c].mu_s = mu_s_per_mm;
        self.comps[c].phase = phase;
    }

    pub fn new(o: &OpticalData, g: &PlainGeometry) -> Self {
        let n = o.grid.len();
        let comps = o
            .components
            .iter()
            .map(|c| {
                // μ = N σ with N = f / V̄, computed here from the cross-sections.
                let (mu_s, mu_a) = match &c.extinction {
                    Extinction::Particles {
                        sigma_sca_mm2,
                        sigma_abs_mm2,
                        mean_particle_volume_mm3,
                        ..
                    } => {
                        let number_per_mm3 = g.volume_fraction / mean_particle_volume_mm3;
                        (
                            sigma_sca_mm2.iter().map(|s| s * number_per_mm3).collect(),
                            sigma_abs_mm2.iter().map(|s| s * number_per_mm3).collect(),
                        )
                    }
                    Extinction::Bulk {
                        mu_s_per_mm,
                        mu_a_per_mm,
                    } => (mu_s_per_mm.clone(), mu_a_per_mm.clone()),
                };
                PlainComponent {
                    mu_s,
                    mu_a,
                    phase: c.phase.iter().map(PlainPhase::from_phase).collect(),
                    fluor: c.fluorescence.as_ref().map(|f| {
                        (
                            f.quantum_yield.clone(),
                            (0..n)
                                .map(|k| cdf_of(&f.emission_pdf[k * n..(k + 1) * n]))
                                .collect(),
                        )
                    }),
                }
            })
            .collect();
        Self {
            n,
            source_cdf: cdf_of(&o.source_photon_pdf),
            source_half_mm: [0.5 * g.source_size_mm[0], 0.5 * g.source_size_mm[1]],
            die_half_mm: [0.5 * g.die_size_mm[0], 0.5 * g.die_size_mm[1]],
            die_r: o.die_reflectance.clone(),
            sub_r: o.substrate_reflectance.clone(),
            radius: g.radius_mm,
            z0: g.gap_mm,
            z1: g.gap_mm + g.height_mm,
            index: o.cap_index.clone(),
            binder_mu_a: o.cap_absorption_per_mm.clone(),
            comps,
            zone_half_mm: [0.5 * g.central_zone_mm[0], 0.5 * g.central_zone_mm[1]],
        }
    }
}

type V = [f64; 3];

fn add(a: V, b: V, s: f64) -> V {
    [a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]]
}
fn dot(a: V, b: V) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn unit(a: V) -> V {
    let l = dot(a, a).sqrt();
    [a[0] / l, a[1] / l, a[2] / l]
}

/// A direction at cos θ = mu from `d` with a uniform azimuth.
fn turn(d: V, mu: f64, rng: &mut SplitMix64) -> V {
    let phi = 2.0 * std::f64::consts::PI * rng.next_f64();
    let sin_t = (1.0 - mu * mu).max(0.0).sqrt();
    // Any vector not parallel to d, made perpendicular to it.
    let helper = if d[2].abs() < 0.9 {
        [0.0, 0.0, 1.0]
    } else {
        [1.0, 0.0, 0.0]
    };
    let u = unit(add(helper, d, -dot(helper, d)));
    let v = [
        d[1] * u[2] - d[2] * u[1],
        d[2] * u[0] - d[0] * u[2],
        d[0] * u[1] - d[1] * u[0],
    ];
    let w = add(add([0.0; 3], u, sin_t * phi.cos()), v, sin_t * phi.sin());
    unit(add(w, d, mu))
}

fn lambertian_up(rng: &mut SplitMix64) -> V {
    let mu = rng.next_f64().sqrt();
    let phi = 2.0 * std::f64::consts::PI * rng.next_f64();
    let s = (1.0 - mu * mu).sqrt();
    [s * phi.cos(), s * phi.sin(), mu]
}

fn isotropic(rng: &mut SplitMix64) -> V {
    let mu = 2.0 * rng.next_f64() - 1.0;
    let phi = 2.0 * std::f64::consts::PI * rng.next_f64();
    let s = (1.0 - mu * mu).max(0.0).sqrt();
    [s * phi.cos(), s * phi.sin(), mu]
}

/// Unpolarised Fresnel reflectance in the angle form, going from n1 to n2
/// at cos θi; 1 under total internal reflection.
pub fn fresnel_angle_form(cos_i: f64, n1: f64, n2: f64) -> f64 {
    let ti = cos_i.clamp(0.0, 1.0).acos();
    let st = n1 / n2 * ti.sin();
    if st >= 1.0 {
        return 1.0;
    }
    let tt = st.asin();
    if ti < 1e-7 {
        return ((n1 - n2) / (n1 + n2)).powi(2);
    }
    let rs = ((ti - tt).sin() / (ti + tt).sin()).powi(2);
    let rp = ((ti - tt).tan() / (ti + tt).tan()).powi(2);
    0.5 * (rs + rp)
}

/// Reflects or refracts `d` at a surface of unit normal `nrm` (either way
/// round) from n1 into n2; returns (new direction, refracted?).
fn interface(d: V, nrm: V, n1: f64, n2: f64, rng: &mut SplitMix64) -> (V, bool) {
    // The normal pointing the way the photon goes.
    let fwd = if dot(d, nrm) > 0.0 {
        nrm
    } else {
        [-nrm[0], -nrm[1], -nrm[2]]
    };
    let cos_i = dot(d, fwd).min(1.0);
    let r = fresnel_angle_form(cos_i, n1, n2);
    if rng.next_f64() < r {
        return (unit(add(d, fwd, -2.0 * cos_i)), false);
    }
    // Tangential part scaled by n1/n2, normal part from Snell.
    let tangential = add(d, fwd, -cos_i);
    let eta = n1 / n2;
    let sin_t2 = eta * eta * dot(tangential, tangential);
    let cos_t = (1.0 - sin_t2).max(0.0).sqrt();
    let t = add(
        [
            eta * tangential[0],
            eta * tangential[1],
            eta * tangential[2],
        ],
        fwd,
        cos_t,
    );
    (unit(t), true)
}

/// What a batch of the plain transport counts.
#[derive(Clone, Debug)]
pub struct PlainBatch {
    pub photons: u64,
    /// exit.top, exit.side, exit.bottom, absorbed.die, absorbed.substrate,
    /// absorbed.medium, truncated (the engine's bucket order).
    pub buckets: [u64; 7],
    pub face_spectra: [Vec<f64>; 3],
    pub center_spectrum: Vec<f64>,
    /// Elastic scattering events (the engine's `events[0]` in mono).
    pub scatters: u64,
}

#[derive(Clone, Copy, PartialEq)]
enum Face {
    Top,
    Side,
    Bottom,
}

const MAX_EVENTS: u64 = 1_000_000;

impl PlainScene {
    /// Distance to where a ray from inside leaves the cylinder, and the face.
    fn exit(&self, p: V, d: V) -> (f64, Face, V) {
        let mut best = (f64::INFINITY, Face::Top, [0.0, 0.0, 1.0]);
        if d[2] > 0.0 {
            best = ((self.z1 - p[2]) / d[2], Face::Top, [0.0, 0.0, 1.0]);
        } else if d[2] < 0.0 {
            best = ((self.z0 - p[2]) / d[2], Face::Bottom, [0.0, 0.0, -1.0]);
        }
        let a = d[0] * d[0] + d[1] * d[1];
        if a > 0.0 {
            let b = p[0] * d[0] + p[1] * d[1];
            let c = p[0] * p[0] + p[1] * p[1] - self.radius * self.radius;
            let t = (-b + (b * b - a * c).max(0.0).sqrt()) / a;
            if t < best.0 {
                let q = add(p, d, t);
                best = (t, Face::Side, [q[0] / self.radius, q[1] / self.radius, 0.0]);
            }
        }
        (best.0.max(0.0), best.1, best.2)
    }

    /// Where a ray in air first enters the cylinder: (t, normal), if it does.
    fn entry(&self, p: V, d: V) -> Option<(f64, V)> {
        let r2 = self.radius * self.radius;
        let mut best: Option<(f64, V)> = None;
        let mut consider = |t: f64, nrm: V| {
            if t > 1e-12 && best.is_none_or(|(b, _)| t < b) {
                best = Some((t, nrm));
            }
        };
        for (z, nz) in [(self.z1, 1.0), (self.z0, -1.0)] {
            // From above onto the top, from below onto the bottom.
            if d[2] != 0.0 && (p[2] - z) * nz > 0.0 && d[2] * nz < 0.0 {
                let t = (z - p[2]) / d[2];
                let q = add(p, d, t);
                if q[0] * q[0] + q[1] * q[1] <= r2 {
                    consider(t, [0.0, 0.0, nz]);
                }
            }
        }
        let a = d[0] * d[0] + d[1] * d[1];
        let b = p[0] * d[0] + p[1] * d[1];
        let c = p[0] * p[0] + p[1] * p[1] - r2;
        if a > 0.0 && c > 0.0 && b < 0.0 && b * b - a * c > 0.0 {
            let t = (-b - (b * b - a * c).sqrt()) / a;
            let q = add(p, d, t);
            if q[2] >= self.z0 && q[2] <= self.z1 {
                consider(t, [q[0] / self.radius, q[1] / self.radius, 0.0]);
            }
        }
        best
    }

    fn mu_t(&self, k: usize) -> f64 {
        self.binder_mu_a[k]
            + self
                .comps
                .iter()
                .map(|c| c.mu_s[k] + c.mu_a[k])
                .sum::<f64>()
    }

    /// Traces `photons` photons with `rng`.
    pub fn trace_batch(&self, rng: &mut SplitMix64, photons: u64) -> PlainBatch {
        let n = self.n;
        let mut out = PlainBatch {
            photons,
            buckets: [0; 7],
            face_spectra: [vec![0.0; n], vec![0.0; n], vec![0.0; n]],
            center_spectrum: vec![0.0; n],
            scatters: 0,
        };
        for _ in 0..photons {
            self.trace_photon(rng, &mut out);
        }
        out
    }

    fn trace_photon(&self, rng: &mut SplitMix64, out: &mut PlainBatch) {
        let mut p = [
            (2.0 * rng.next_f64() - 1.0) * self.source_half_mm[0],
            (2.0 * rng.next_f64() - 1.0) * self.source_half_mm[1],
            0.0,
        ];
        let mut d = lambertian_up(rng);
        let mut k = scan(&self.source_cdf, rng.next_f64());
        let mut inside = false;
        let mut last = Face::Bottom;
        let mut top_exit = [0.0; 3];
        for _ in 0..MAX_EVENTS {
            if inside {
                let mu_t = self.mu_t(k);
                let s = if mu_t > 0.0 {
                    -(1.0 - rng.next_f64()).ln() / mu_t
                } else {
                    f64::INFINITY
                };
                let (t_exit, face, nrm) = self.exit(p, d);
                if s >= t_exit {
                    p = add(p, d, t_exit);
                    let (nd, refracted) = interface(d, nrm, self.index[k], 1.0, rng);
                    d = nd;
                    if refracted {
                        inside = false;
                        last = face;
                        top_exit = p;
                    }
                    continue;
                }
                p = add(p, d, s);
                // Which event: scatter by c, absorb by c, the binder.
                let mut x = rng.next_f64() * mu_t;
                let mut done = false;
                for c in &self.comps {
                    if x < c.mu_s[k] {
                        d = turn(d, c.phase[k].sample_mu(rng.next_f64()), rng);
                        out.scatters += 1;
                        done = true;
                        break;
                    }
                    x -= c.mu_s[k];
                }
                if done {
                    continue;
                }
                let mut absorber = None;
                for c in &self.comps {
                    if x < c.mu_a[k] {
                        absorber = Some(c);
                        break;
                    }
                    x -= c.mu_a[k];
                }
                match absorber.and_then(|c| c.fluor.as_ref()) {
                    Some((qy, rows)) if rng.next_f64() < qy[k] => {
                        k = scan(&rows[k], rng.next_f64());
                        d = isotropic(rng);
                    }
                    _ => {
                        out.buckets[5] += 1;
                        return;
                    }
                }
            } else {
                let t_floor = if d[2] < 0.0 {
                    -p[2] / d[2]
                } else {
                    f64::INFINITY
                };
                if let Some((t, nrm)) = self.entry(p, d) {
                    if t < t_floor {
                        p = add(p, d, t);
                        let (nd, refracted) = interface(d, nrm, 1.0, self.index[k], rng);
                        d = nd;
                        inside = refracted;
                        continue;
                    }
                }
                if !t_floor.is_finite() {
                    self.escape(out, last, top_exit, k);
                    return;
                }
                let q = add(p, d, t_floor);
                let on_die = q[0].abs() <= self.die_half_mm[0] && q[1].abs() <= self.die_half_mm[1];
                let (refl, bucket) = if on_die {
                    (self.die_r[k], 3)
                } else if let Some(sub) = &self.sub_r {
                    (sub[k], 4)
                } else {
                    self.escape(out, last, top_exit, k);
                    return;
                };
                if rng.next_f64() < refl {
                    p = [q[0], q[1], 0.0];
                    d = lambertian_up(rng);
                } else {
                    out.buckets[bucket] += 1;
                    return;
                }
            }
        }
        out.buckets[6] += 1;
    }

    fn escape(&self, out: &mut PlainBatch, last: Face, top_exit: V, k: usize) {
        let f = match last {
            Face::Top => 0,
            Face::Side => 1,
            Face::Bottom => 2,
        };
        out.buckets[f] += 1;
        out.face_spectra[f][k] += 1.0;
        if last == Face::Top
            && top_exit[0].abs() <= self.zone_half_mm[0]
            && top_exit[1].abs() <= self.zone_half_mm[1]
        {
            out.center_spectrum[k] += 1.0;
        }
    }
}
