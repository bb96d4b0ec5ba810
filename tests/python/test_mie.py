"""Cross-check of `stokes mie` against an independent Mie implementation:
the Bohren & Huffman (1983, eqs. 4.53, 4.61, 4.62) series written directly
with scipy's spherical Bessel functions (no recurrences shared with the Rust
code), for small and moderate size parameters where scipy's direct
evaluation is accurate."""
import numpy as np
import pytest
from scipy.special import spherical_jn, spherical_yn

from conftest import stokes_json


def bh_mie(x, m, angles_deg):
    nmax = int(x + 4.05 * x ** (1 / 3) + 2)
    n = np.arange(1, nmax + 1)
    mx = m * x
    psi = x * spherical_jn(n, x)
    dpsi = spherical_jn(n, x) + x * spherical_jn(n, x, derivative=True)
    xi = x * (spherical_jn(n, x) + 1j * spherical_yn(n, x))
    dxi = (spherical_jn(n, x) + 1j * spherical_yn(n, x)) + x * (
        spherical_jn(n, x, derivative=True) + 1j * spherical_yn(n, x, derivative=True))
    psim = mx * spherical_jn(n, mx)
    dpsim = spherical_jn(n, mx) + mx * spherical_jn(n, mx, derivative=True)
    a = (m * psim * dpsi - psi * dpsim) / (m * psim * dxi - xi * dpsim)
    b = (psim * dpsi - m * psi * dpsim) / (psim * dxi - m * xi * dpsim)
    qext = 2 / x**2 * np.sum((2 * n + 1) * (a + b).real)
    qsca = 2 / x**2 * np.sum((2 * n + 1) * (abs(a) ** 2 + abs(b) ** 2))
    g = 4 / x**2 / qsca * (
        np.sum(n[:-1] * (n[:-1] + 2) / (n[:-1] + 1) * (a[:-1] * a[1:].conj() + b[:-1] * b[1:].conj()).real)
        + np.sum((2 * n + 1) / (n * (n + 1)) * (a * b.conj()).real))
    phase = []
    for t in angles_deg:
        mu = np.cos(np.radians(t))
        pi = np.zeros(nmax + 1)
        tau = np.zeros(nmax + 1)
        pi[1] = 1.0
        tau[1] = mu
        for k in range(2, nmax + 1):
            pi[k] = (2 * k - 1) / (k - 1) * mu * pi[k - 1] - k / (k - 1) * pi[k - 2]
            tau[k] = k * mu * pi[k] - (k + 1) * pi[k - 1]
        w = (2 * n + 1) / (n * (n + 1))
        s1 = np.sum(w * (a * pi[1:] + b * tau[1:]))
        s2 = np.sum(w * (a * tau[1:] + b * pi[1:]))
        phase.append((abs(s1) ** 2 + abs(s2) ** 2) / (2 * np.pi * x**2 * qsca))
    return qext, qsca, g, phase


@pytest.mark.parametrize("x,m", [(0.3, 1.5 + 0.0j), (1.0, 1.5 + 0.1j), (5.0, 2.0 / 1.5 + 1e-3j), (20.0, 1.33 + 0.01j)])
def test_stokes_mie_matches_an_independent_series(x, m):
    angles = [0, 10, 45, 90, 135, 180]
    v = stokes_json("mie", "--x", repr(x), "--m-re", repr(m.real), "--m-im", repr(m.imag),
                    "--angles", ",".join(map(str, angles)))
    qext, qsca, g, phase = bh_mie(x, m, angles)
    assert v["qext"] == pytest.approx(qext, rel=1e-9)
    assert v["qsca"] == pytest.approx(qsca, rel=1e-9)
    assert v["g"] == pytest.approx(g, rel=1e-8, abs=1e-12)
    for (t, p), ref in zip(v["phase"], phase):
        assert p == pytest.approx(ref, rel=1e-8), t
