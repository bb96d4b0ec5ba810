"""Our own spectra.csv gives the run's colour elsewhere (issue 17, item 2).

`stokes run` on a small fluorescent scene, then the top-face spectrum of its
spectra.csv through `stokes color` and through colour-science 0.4.7; both
must give the run's metrics.json `top.x`, `top.y` (1e-4) and `top.cct_k`
(1e-4 relative).

spectra.csv holds bin averages per nm on the run's grid: the exact XYZ of
such a spectrum is X = sum_i phi_i * integral over bin i of xbar (the CIE 1931
2-degree functions, linear between their 1 nm values). We give colour-science
its own CMFs integrated over our bins that way, and let it do the rest
(XYZ -> xy -> CCT by Ohno 2013). Left to sample its CMFs at the 5 nm centres
instead, colour-science differs from the bin integral by ~1e-4 in y and
~3e-4 in CCT on this spectrum (the sampling convention, not the light); that
is checked with its own, looser tolerance.

The photon columns (top, side, bottom) are photons per nm: taken as power
they move the CCT by hundreds of kelvin (the bug of the issue), and
`stokes color --unit photons` (E = hc/lambda) gives the run's colour again.
"""
import csv
import json
import warnings

import numpy as np
import pytest

from conftest import run_stokes, stokes_json

warnings.filterwarnings("ignore")
colour = pytest.importorskip("colour")

SCENE = """
name = "spectra-csv-colour"
[grid]
min_nm = 380
max_nm = 780
step_nm = 5
[source]
shape = "square"
size_mm = [1.0, 1.0]
emission = "lambertian"
spectrum = { gaussian = { peak_nm = 450, fwhm_nm = 20 } }
power_w = 1.0
[die]
size_mm = [1.0, 1.0]
reflectance = 0.6
[cap]
shape = "cylinder"
radius_mm = 1.25
height_mm = 0.25
gap_mm = 0.005
index = 1.5
[[cap.components]]
kind = "bulk"
scattering_per_mm = 10.0
anisotropy = 0.5
absorption_per_mm = { gaussian = { peak_nm = 455, fwhm_nm = 60, peak = 4.0 } }
fluorescence = { emission = { gaussian = { peak_nm = 567, fwhm_nm = 120 } }, quantum_yield = 0.9 }
[tally]
pixels = 8
angle_bins = 9
"""


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("spectra_csv")
    (d / "s.toml").write_text(SCENE)
    run_stokes("run", d / "s.toml", "-o", d / "out", "--photons", "20000", "--seed", "7", "--threads", "1", "-q")
    metrics = json.loads((d / "out" / "metrics.json").read_text())
    rows = list(csv.DictReader(open(d / "out" / "spectra.csv")))
    return d / "out", metrics, rows


def column(rows, name):
    return np.array([float(r[name]) for r in rows])


def bin_edges(wl):
    """Edges of the bins whose centres are wl (half-width end bins)."""
    return np.concatenate([[wl[0]], 0.5 * (wl[1:] + wl[:-1]), [wl[-1]]])


def cmfs_integrated_over_bins(wl):
    """colour-science's CIE 1931 2-degree CMFs (1 nm), linear between the table
    values and zero outside them, averaged over each bin: the exact integral
    (the integrand is piecewise linear with knots on a 0.05 nm mesh)."""
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    edges = bin_edges(wl)
    out = np.zeros((len(wl), 3))
    for i, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
        fine = np.linspace(a, b, int(round((b - a) / 0.05)) + 1)
        for j in range(3):
            f = np.interp(fine, cmfs.wavelengths, cmfs.values[:, j], left=0.0, right=0.0)
            out[i, j] = np.trapezoid(f, fine) / (b - a)
    return out


def xy_cct(XYZ):
    xy = colour.XYZ_to_xy(XYZ)
    cct, _duv = colour.uv_to_CCT(colour.xy_to_UCS_uv(xy), method="Ohno 2013")
    return xy, cct


def test_spectra_csv_has_the_contract_columns_and_power_columns(run):
    out, m, rows = run
    header = open(out / "spectra.csv").readline().strip().split(",")
    assert header[:4] == ["wavelength_nm", "top", "side", "bottom"]
    assert header[4:] == ["top_w_per_nm", "side_w_per_nm", "bottom_w_per_nm"]
    wl = column(rows, "wavelength_nm")
    width = np.diff(bin_edges(wl))
    # power columns integrate to the radiant power per watt of source, photon columns to the bucket
    assert np.sum(column(rows, "top_w_per_nm") * width) == pytest.approx(
        m["top"]["radiant_w"] / m["power"]["in_w"], rel=1e-8)
    assert np.sum(column(rows, "top") * width) == pytest.approx(m["buckets"]["exit.top"], rel=1e-8)


def test_stokes_color_and_colour_science_reproduce_the_run(run):
    out, m, rows = run
    top = m["top"]
    assert top["cct_k"] is not None
    ours = stokes_json("color", out / "spectra.csv", "--column", "top_w_per_nm")
    assert ours["unit"] == "power" and ours["column"] == "top_w_per_nm"
    assert abs(ours["x"] - top["x"]) < 1e-4
    assert abs(ours["y"] - top["y"]) < 1e-4
    assert ours["cct_k"] == pytest.approx(top["cct_k"], rel=1e-4)
    # Ra, R9, Rf, Rg of the metrics are the same computation as `stokes color`
    for k in ("ra", "r9", "tm30_rf", "tm30_rg"):
        assert ours[k] == pytest.approx(top[k], abs=1e-6), k

    wl = column(rows, "wavelength_nm")
    power = column(rows, "top_w_per_nm") * np.diff(bin_edges(wl))
    XYZ = power @ cmfs_integrated_over_bins(wl)
    xy, cct = xy_cct(XYZ)
    assert abs(xy[0] - top["x"]) < 1e-4
    assert abs(xy[1] - top["y"]) < 1e-4
    assert cct == pytest.approx(top["cct_k"], rel=1e-4)

    # colour-science's own sampling of the CMFs at the 5 nm centres
    sd = colour.SpectralDistribution(dict(zip(wl, column(rows, "top_w_per_nm"))))
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"].copy().align(sd.shape)
    xy_s, cct_s = xy_cct(colour.sd_to_XYZ(sd, cmfs, method="Integration"))
    assert abs(xy_s[0] - top["x"]) < 3e-4 and abs(xy_s[1] - top["y"]) < 3e-4
    assert cct_s == pytest.approx(top["cct_k"], rel=1e-3)


def test_photon_columns_are_not_power(run):
    out, m, rows = run
    top = m["top"]
    # refused without a unit: the column name does not say
    p = run_stokes("color", out / "spectra.csv", "--column", "top", check=False)
    assert p.returncode == 2 and "--unit" in p.stderr
    # photons taken as power: too warm, as in the issue (hundreds of kelvin low)
    wrong = stokes_json("color", out / "spectra.csv", "--column", "top", "--unit", "power")
    assert wrong["cct_k"] < top["cct_k"] - 100
    # photons converted by E = hc/lambda: the run's colour
    right = stokes_json("color", out / "spectra.csv", "--column", "top", "--unit", "photons")
    assert abs(right["x"] - top["x"]) < 1e-4 and abs(right["y"] - top["y"]) < 1e-4
    assert right["cct_k"] == pytest.approx(top["cct_k"], rel=1e-4)
    # and so does colour-science on photons x hc/lambda
    wl = column(rows, "wavelength_nm")
    power = column(rows, "top") * np.diff(bin_edges(wl)) * (6.62607015e-34 * 299792458.0 / (wl * 1e-9))
    xy, cct = xy_cct(power @ cmfs_integrated_over_bins(wl))
    assert abs(xy[0] - top["x"]) < 1e-4 and cct == pytest.approx(top["cct_k"], rel=1e-4)
