"""`stokes color` against colour-science 0.4.7 (issue 2).

Six spectra of different character, written at 1 nm over 360-830 nm (D65:
360-780 nm, where its table ends) and given to colour-science as the same
samples. Tolerances (issue 2): xy and u'v' 1e-4, CCT 0.1 % (Ohno 2013),
Duv 1e-4, Ra and R9 0.5, LER 0.2 %; TM-30 Rf and Rg (optional in issue 2)
also to 0.5.

colour-science is the reference implementation; the remaining differences
are ours integrating the piecewise-linear interpolants over 1 nm bins where
colour-science sums the samples (second order in the 1 nm step), and
Planck's c2 (CODATA 1.438777e-2 vs colour's 1.4388e-2 m K).
"""
import warnings

import numpy as np
import pytest

from conftest import stokes_json

warnings.filterwarnings("ignore")
colour = pytest.importorskip("colour")
from colour import SpectralDistribution, SpectralShape  # noqa: E402

FWHM_PER_SIGMA = 2.0 * np.sqrt(2.0 * np.log(2.0))
L = np.arange(360.0, 831.0, 1.0)


def gauss(peak, fwhm):
    return np.exp(-0.5 * ((L - peak) / (fwhm / FWHM_PER_SIGMA)) ** 2)


def d65():
    sd = colour.SDS_ILLUMINANTS["D65"].copy().align(SpectralShape(360, 780, 1))
    return sd.wavelengths, sd.values


def illuminant_a():
    sd = colour.sd_CIE_standard_illuminant_A(SpectralShape(360, 830, 1))
    return sd.wavelengths, sd.values


SPECTRA = {
    "blue_led_450_20": lambda: (L, gauss(450, 20)),
    "phosphor_567_120": lambda: (L, gauss(567, 120)),
    "mix_cool_6300K": lambda: (L, gauss(450, 20) + 0.45 * gauss(567, 120)),
    "mix_warm_3100K": lambda: (L, 0.25 * gauss(450, 20) + gauss(590, 130)),
    # 4000-5000 K: TM-30 blends Planck and daylight at the test CCT here
    "mix_neutral_4900K": lambda: (L, gauss(450, 20) + 0.8 * gauss(567, 120)),
    "illuminant_A": illuminant_a,
    "illuminant_D65": d65,
}


def write_csv(path, wl, v):
    with open(path, "w") as f:
        f.write("wavelength_nm,value\n")
        for a, b in zip(wl, v):
            f.write(f"{a:g},{b:.12g}\n")


def reference(wl, v):
    """Everything colour-science says about the spectrum (same samples)."""
    sd = SpectralDistribution(dict(zip(wl, v)))
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"].copy().trim(sd.shape)
    XYZ = colour.sd_to_XYZ(sd, cmfs)
    xy = colour.XYZ_to_xy(XYZ)
    uv_prime = colour.xy_to_Luv_uv(xy)
    uv_1960 = colour.xy_to_UCS_uv(xy)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cct, duv = colour.uv_to_CCT(uv_1960, method="Ohno 2013")
    edge = any("planckian table bound" in str(w.message) for w in caught)
    cri = colour.colour_rendering_index(sd, additional_data=True)
    tm30 = None if edge else colour.quality.colour_fidelity_index_ANSIIESTM3018(sd.copy(), additional_data=True)  # it trims its input in place
    return {
        "tm30": tm30,
        "XYZ": XYZ / XYZ[1] * 100.0,
        "xy": xy,
        "uv_prime": uv_prime,
        "cct": cct,
        "duv": duv,
        "cct_at_table_edge": edge,
        "ra": cri.Q_a,
        "r": [cri.Q_as[i].Q_a for i in range(1, 15)],
        "ler": colour.luminous_efficacy(sd),
    }


@pytest.mark.parametrize("name", list(SPECTRA))
def test_color_matches_colour_science(tmp_path, name):
    wl, v = SPECTRA[name]()
    path = tmp_path / f"{name}.csv"
    write_csv(path, wl, v)
    ours = stokes_json("color", path)
    ref = reference(wl, v)

    assert ours["Y"] == pytest.approx(100.0, abs=1e-9)
    # X, Z relative to Y = 100: no tolerance in issue 2; 0.1 % (a saturated
    # blue has X/Y ~ 8, where the 1e-4 xy tolerance is ~0.1 % of X)
    for k, i in (("X", 0), ("Z", 2)):
        assert ours[k] == pytest.approx(ref["XYZ"][i], rel=1e-3), k
    assert abs(ours["x"] - ref["xy"][0]) < 1e-4
    assert abs(ours["y"] - ref["xy"][1]) < 1e-4
    assert abs(ours["u_prime"] - ref["uv_prime"][0]) < 1e-4
    assert abs(ours["v_prime"] - ref["uv_prime"][1]) < 1e-4
    assert ours["ler_lm_per_w"] == pytest.approx(ref["ler"], rel=2e-3)

    if ref["cct_at_table_edge"]:
        # colour-science warns that the nearest locus point is the end of its
        # 1000-100000 K table and extrapolates; we report the CCT (and the CRI,
        # which needs it) as undefined instead.
        assert name == "blue_led_450_20"
        assert ours["cct_k"] is None and ours["duv"] is None
        assert ours["ra"] is None and ours["r9"] is None
        assert ours["tm30_rf"] is None and ours["tm30_rg"] is None
        return
    assert ours["cct_k"] == pytest.approx(ref["cct"], rel=1e-3)
    assert abs(ours["duv"] - ref["duv"]) < 1e-4
    assert abs(ours["delta_uv_planck"] - ref["duv"]) < 1e-4
    assert abs(ours["ra"] - ref["ra"]) < 0.5
    assert abs(ours["r9"] - ref["r"][8]) < 0.5
    assert len(ours["r"]) == 14
    for a, b in zip(ours["r"], ref["r"]):
        assert abs(a - b) < 0.5
    tm = ref["tm30"]
    assert abs(ours["tm30_rf"] - tm.R_f) < 0.5
    assert abs(ours["tm30_rg"] - tm.R_g) < 0.5
    for a, b in zip(ours["tm30_rf_hue"], tm.R_fs):
        assert abs(a - b) < 0.5
    for a, b in zip(ours["tm30_rcs_hue"], tm.R_cs):
        assert abs(a - b) < 0.5  # percent
    # Robertson's CCT: colour-science's own Robertson implementation
    cct_r, _ = colour.temperature.uv_to_CCT_Robertson1968(colour.xy_to_UCS_uv(ref["xy"]))
    assert ours["cct_robertson_k"] == pytest.approx(cct_r, rel=1e-3)
    # linear sRGB of XYZ with Y = 1 and the deviation from white
    rgb = colour.XYZ_to_RGB(
        ref["XYZ"] / 100.0, colour.RGB_COLOURSPACES["sRGB"], apply_cctf_encoding=False
    ) if hasattr(colour, "XYZ_to_RGB") else None
    if rgb is not None:
        # colour-science's sRGB matrix is derived from the primaries (not the
        # 4-digit IEC matrix we use): agreement to ~1e-3
        for k, c in zip("RGB", rgb):
            assert abs(ours[k] - c) < 2e-3, k
        w = sum(rgb) / 3
        d = np.sqrt(sum((c - w) ** 2 for c in rgb)) / w
        assert abs(ours["d"] - d) < 5e-3


def test_reference_illuminants_classify(tmp_path):
    """Illuminant A renders perfectly (it is its own reference) and D65 nearly."""
    for name, ra_min in (("illuminant_A", 99.9), ("illuminant_D65", 99.0)):
        wl, v = SPECTRA[name]()
        p = tmp_path / f"{name}.csv"
        write_csv(p, wl, v)
        ours = stokes_json("color", p)
        assert ours["ra"] > ra_min, name
    # ANSI C78.377: A (2856 K, Duv ~ 0) is inside the 2700K quadrangle
    # (2580-2870 K); D65 (6504 K, Duv ~ 0.003) inside the 6500K one.
    assert stokes_json("color", tmp_path / "illuminant_D65.csv")["ansi_quadrangle"] == "6500K"
    assert stokes_json("color", tmp_path / "illuminant_A.csv")["ansi_quadrangle"] == "2700K"
