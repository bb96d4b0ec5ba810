//! The one spectral pass of every poly update (module doc of [`super`],
//! "Speed"): w_m ← w_m · g_m · scale + c · e_m fused with the sums S, T, A,
//! B of the new spectrum, in plain Rust or, where the CPU has AVX2, in
//! 256-bit registers with the same products in the same lane order (no
//! FMA), so the tallies are bitwise the same on every CPU.

use super::poly::Packet;
use super::Transport;

/// Spectrum sums outside [1/RESCALE, RESCALE] are renormalised (exactly
/// compensated: only the ratio w/S matters).
const RESCALE: f64 = 1e100;

/// Whether this CPU has AVX2 (checked once, in `from_setup`).
pub(super) fn detect_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

impl Transport {
    /// The one pass of every spectral update:
    /// w_m ← w_m · g_m · scale + c · e_m, returning S = Σ w, T = Σ w t,
    /// A = Σ w s, B = Σ w f of the new spectrum (four lanes of partial sums,
    /// a fixed order: deterministic), and rescaling w if S left
    /// [1/RESCALE, RESCALE]. Runs the same arithmetic in 256-bit registers
    /// where the CPU has AVX2 (no FMA contraction: results are bitwise the
    /// same either way).
    #[inline]
    pub(super) fn fused_update(&self, p: &mut Packet, g: &[f64], scale: f64, e: &[f64], c: f64) {
        #[cfg(target_arch = "x86_64")]
        {
            if self.avx2 {
                // SAFETY: AVX2 support was detected at run time in `from_setup`.
                unsafe { fused_update_avx2(self, p, g, scale, e, c) };
                return;
            }
        }
        fused_update_body(self, p, g, scale, e, c);
    }
}

/// See [`Transport::fused_update`].
/// w_m ← w_m · g_m · scale + c · e_m, returning S = Σ w, T = Σ w t,
/// A = Σ w s, B = Σ w f of the new spectrum (four lanes of partial sums,
/// a fixed order: deterministic), and rescaling w if S left
/// [1/RESCALE, RESCALE].
#[inline(always)]
fn fused_update_body(tr: &Transport, p: &mut Packet, g: &[f64], scale: f64, e: &[f64], c: f64) {
    let np = tr.np;
    let (mut s4, mut t4, mut a4, mut b4) = ([0.0f64; 4], [0.0f64; 4], [0.0f64; 4], [0.0f64; 4]);
    let chunks = p.w[..np]
        .chunks_exact_mut(4)
        .zip(g[..np].chunks_exact(4))
        .zip(e[..np].chunks_exact(4))
        .zip(tr.t_k[..np].chunks_exact(4))
        .zip(tr.s_k[..np].chunks_exact(4))
        .zip(tr.f_k[..np].chunks_exact(4));
    for (((((w, g), e), tk), sk), fk) in chunks {
        for l in 0..4 {
            let x = w[l] * g[l] * scale + c * e[l];
            w[l] = x;
            s4[l] += x;
            t4[l] += x * tk[l];
            a4[l] += x * sk[l];
            b4[l] += x * fk[l];
        }
    }
    finish_sums(p, s4, t4, a4, b4);
}

/// [`fused_update_body`] in AVX2 registers: lane l of each accumulator sums
/// bins 4j + l exactly as the scalar body does, and each product is formed in
/// the same order (no FMA), so the results are bitwise identical.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn fused_update_avx2(
    tr: &Transport,
    p: &mut Packet,
    g: &[f64],
    scale: f64,
    e: &[f64],
    c: f64,
) {
    use std::arch::x86_64::*;
    let np = tr.np;
    assert!(p.w.len() >= np && g.len() >= np && e.len() >= np && tr.t_k.len() >= np);
    assert!(tr.s_k.len() >= np && tr.f_k.len() >= np);
    let (w, g, e) = (p.w.as_mut_ptr(), g.as_ptr(), e.as_ptr());
    let (tk, sk, fk) = (tr.t_k.as_ptr(), tr.s_k.as_ptr(), tr.f_k.as_ptr());
    let (vs, vc) = (_mm256_set1_pd(scale), _mm256_set1_pd(c));
    let (mut s4, mut t4, mut a4, mut b4) = (
        _mm256_setzero_pd(),
        _mm256_setzero_pd(),
        _mm256_setzero_pd(),
        _mm256_setzero_pd(),
    );
    let mut i = 0;
    while i < np {
        // SAFETY: i + 4 ≤ np ≤ every slice's length (asserted above).
        let x = _mm256_add_pd(
            _mm256_mul_pd(
                _mm256_mul_pd(_mm256_loadu_pd(w.add(i)), _mm256_loadu_pd(g.add(i))),
                vs,
            ),
            _mm256_mul_pd(vc, _mm256_loadu_pd(e.add(i))),
        );
        _mm256_storeu_pd(w.add(i), x);
        s4 = _mm256_add_pd(s4, x);
        t4 = _mm256_add_pd(t4, _mm256_mul_pd(x, _mm256_loadu_pd(tk.add(i))));
        a4 = _mm256_add_pd(a4, _mm256_mul_pd(x, _mm256_loadu_pd(sk.add(i))));
        b4 = _mm256_add_pd(b4, _mm256_mul_pd(x, _mm256_loadu_pd(fk.add(i))));
        i += 4;
    }
    let lanes = |v: __m256d| {
        let mut out = [0.0f64; 4];
        _mm256_storeu_pd(out.as_mut_ptr(), v);
        out
    };
    finish_sums(p, lanes(s4), lanes(t4), lanes(a4), lanes(b4));
}

/// Adds the four lanes of each sum in a fixed order and rescales w if S left
/// [1/RESCALE, RESCALE] (only the ratio w/S matters).
#[inline(always)]
fn finish_sums(p: &mut Packet, s4: [f64; 4], t4: [f64; 4], a4: [f64; 4], b4: [f64; 4]) {
    let sum4 = |v: [f64; 4]| (v[0] + v[1]) + (v[2] + v[3]);
    p.s = sum4(s4);
    p.t = sum4(t4);
    p.a = sum4(a4);
    p.b = sum4(b4);
    if !(p.s > 1.0 / RESCALE && p.s < RESCALE) && p.s > 0.0 {
        let r = 1.0 / p.s;
        p.w.iter_mut().for_each(|x| *x *= r);
        p.s = 1.0;
        p.t *= r;
        p.a *= r;
        p.b *= r;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::reference_like_setup;
    use crate::rng::Rng;

    /// The AVX2 pass must give bitwise the same spectrum and sums as the
    /// scalar one (tallies are reproducible whichever the CPU runs).
    #[test]
    fn avx2_pass_is_bitwise_the_scalar_pass() {
        let t = Transport::from_setup(reference_like_setup(0.12)).unwrap();
        if !t.avx2 {
            // A counted skip (listed at the end of `make test`), not a pass.
            testkit::skip(
                "trace::transport::spectral_pass::avx2_pass_is_bitwise_the_scalar_pass",
                "this CPU has no AVX2, so the AVX2 pass cannot be compared",
            );
            return;
        }
        let mut rng = Rng::for_batch(9, 0);
        let (mut p1, mut p2) = (Packet::new(t.np), Packet::new(t.np));
        for _ in 0..50 {
            for k in 0..t.n {
                p1.w[k] = rng.uniform() * 1e-3;
            }
            p2.w.copy_from_slice(&p1.w);
            let e = &t.fluor[0].as_ref().unwrap().emission_pad[20 * t.np..21 * t.np];
            let (scale, c) = (rng.uniform(), rng.uniform());
            fused_update_body(&t, &mut p1, &t.s_k, scale, e, c);
            unsafe { fused_update_avx2(&t, &mut p2, &t.s_k, scale, e, c) };
            assert_eq!(p1.w, p2.w);
            assert_eq!((p1.s, p1.t, p1.a, p1.b), (p2.s, p2.t, p2.a, p2.b));
        }
    }
}
