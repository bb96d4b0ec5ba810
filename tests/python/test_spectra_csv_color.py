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


def ansi_table_of_the_docs():
    """docs/reference.md's ANSI C78.377-2017 Table 1 ("### bin"): nominal ->
    (target CCT, tolerance, target Duv), read from the page a user reads."""
    from pathlib import Path
    text = (Path(__file__).resolve().parents[2] / "docs" / "reference.md").read_text()
    section = text.split("### bin", 1)[1].split("\n### ", 1)[0]
    table = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 4 and cells[0].endswith("K") and cells[0][:-1].isdigit():
            table[cells[0]] = (float(cells[1]), float(cells[2]), float(cells[3]))
    assert len(table) == 10, table
    return table


def test_the_ansi_bin_and_steps_follow_table_1_through_colour_science(run):
    # metrics.json's bin.* against the standard's rule written here from the
    # docs' table, on colour-science's CCT and Duv of the top spectrum: the
    # quadrangle |CCT - T| <= dT, |Duv - Duv0(CCT)| <= 0.006 (in CCT-Duv
    # coordinates, equal to the straight-edged (x, y) quadrangle but within
    # ~1e-5 of its edges), and steps 7 * sqrt((dCCT/dT)^2 + (dDuv/0.006)^2)
    # from the nearest centre.
    out, m, rows = run
    wl = column(rows, "wavelength_nm")
    power = column(rows, "top_w_per_nm") * np.diff(bin_edges(wl))
    xy = colour.XYZ_to_xy(power @ cmfs_integrated_over_bins(wl))
    cct, duv = colour.uv_to_CCT(colour.xy_to_UCS_uv(xy), method="Ohno 2013")
    table = ansi_table_of_the_docs()

    def centre_line(t):
        return 0.0 if t < 2780 else 57700 / t**2 - 44.6 / t + 0.00854

    def steps(t0, dt, d0):
        return 7 * np.hypot((cct - t0) / dt, (duv - d0) / 0.006)

    inside = [n for n, (t0, dt, _) in table.items()
              if abs(cct - t0) <= dt and abs(duv - centre_line(cct)) <= 0.006]
    nearest = min(table, key=lambda n: steps(*table[n]))
    b = m["bin"]
    assert b["ansi"] == (inside[0] if inside else "outside"), (cct, duv, b)
    assert b["nearest"] == nearest
    assert b["sdcm"] == pytest.approx(steps(*table[nearest]), abs=0.02)
    assert b["sdcm_stderr"] > 0
    # `stokes color` names the same quadrangle
    ours = stokes_json("color", out / "spectra.csv", "--column", "top_w_per_nm")
    assert ours["ansi_quadrangle"] == (None if b["ansi"] == "outside" else b["ansi"])


@pytest.mark.parametrize("duv_offset", [0.0, 0.0055, -0.0065])
def test_ansi_bins_of_planckian_and_tinted_spectra_agree_with_table_1(tmp_path, duv_offset):
    # Spectra of known chromaticity at every nominal target CCT, either side
    # of each shared CCT edge, and off the centre line (inside and outside
    # the ±0.006 Duv tolerance): `stokes color`'s quadrangle against the rule
    # written here from the docs' table with colour-science's CCT and Duv. A
    # tint is made by adding a little narrow-band green (Duv > 0) or red
    # (Duv < 0) to a Planckian, then measured by colour-science.
    table = ansi_table_of_the_docs()

    def centre_line(t):
        return 0.0 if t < 2780 else 57700 / t**2 - 44.6 / t + 0.00854

    temps = [t0 for t0, _, _ in table.values()]
    temps += [t0 + s * (dt + 15) for t0, dt, _ in table.values() for s in (-1, 1)]
    wl = np.arange(360.0, 831.0, 1.0)
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    cmf = np.array([np.interp(wl, cmfs.wavelengths, cmfs.values[:, j]) for j in range(3)]).T
    seen_inside = 0
    for t in temps:
        c2 = 1.438776877e-2
        planck = (wl * 1e-9) ** -5 / np.expm1(c2 / (wl * 1e-9 * t))
        planck /= planck.max()
        band = np.exp(-0.5 * ((wl - (530.0 if duv_offset > 0 else 620.0)) / 8.0) ** 2)
        # the amount of band that moves Duv by the offset, by bisection
        lo, hi = 0.0, 1.0
        spd = planck
        for _ in range(30):
            k = 0.5 * (lo + hi)
            spd = planck + k * band
            _, duv = colour.uv_to_CCT(colour.xy_to_UCS_uv(colour.XYZ_to_xy(spd @ cmf)), method="Ohno 2013")
            _, duv0 = colour.uv_to_CCT(colour.xy_to_UCS_uv(colour.XYZ_to_xy(planck @ cmf)), method="Ohno 2013")
            if abs(duv - duv0) < abs(duv_offset):
                lo = k
            else:
                hi = k
        if duv_offset == 0.0:
            spd = planck
        cct, duv = colour.uv_to_CCT(colour.xy_to_UCS_uv(colour.XYZ_to_xy(spd @ cmf)), method="Ohno 2013")
        f = tmp_path / f"s{t:.0f}.csv"
        f.write_text("wavelength_nm,power\n" + "".join(f"{a:.1f},{b:.12e}\n" for a, b in zip(wl, spd)))
        got = stokes_json("color", f)["ansi_quadrangle"]
        inside = [n for n, (t0, dt, _) in table.items()
                  if abs(cct - t0) <= dt and abs(duv - centre_line(cct)) <= 0.006]
        assert got == (inside[0] if inside else None), (t, cct, duv, got)
        seen_inside += bool(inside)
    if duv_offset == 0.0:
        assert seen_inside == len(temps) - 2  # all but beyond the warmest and coolest edges
    if duv_offset < -0.0062:
        assert seen_inside == 0
