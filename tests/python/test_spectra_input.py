"""Spectrum CSV input through the CLI (`stokes color`): bad files are refused
with exit code 2 and a message naming the file and line; resampling onto a
coarse --grid keeps the power of a narrow line."""
import numpy as np
import pytest

from conftest import run_stokes, stokes_json

GOOD_HEAD = "wavelength_nm,value\n"

BAD = {
    # name: (content, line named in the message, words in the message)
    "no_header": ("400,1\n500,2\n600,1\n", 1, "missing header"),
    "not_a_number": (GOOD_HEAD + "400,1\n500,abc\n600,1\n", 3, "not a number"),
    "nan": (GOOD_HEAD + "400,1\n500,nan\n600,1\n", 3, "finite"),
    "infinite": (GOOD_HEAD + "400,1\n500,1\n600,inf\n", 4, "finite"),
    "negative": (GOOD_HEAD + "400,1\n500,-2\n600,1\n", 3, "negative"),
    "duplicate_wavelength": (GOOD_HEAD + "400,1\n500,1\n500,1\n", 4, "strictly increase"),
    "decreasing": (GOOD_HEAD + "400,1\n600,1\n500,1\n", 4, "strictly increase"),
    "one_point": (GOOD_HEAD + "550,1\n", 2, "at least two"),
    "three_columns": (GOOD_HEAD + "400,1,2\n500,1,2\n", 2, "the header has 2 columns"),
}


@pytest.mark.parametrize("name", list(BAD))
def test_bad_csv_exits_2_naming_file_and_line(tmp_path, name):
    content, line, words = BAD[name]
    p = tmp_path / f"{name}.csv"
    p.write_text(content)
    r = run_stokes("color", p, check=False)
    assert r.returncode == 2, r.stderr
    assert r.stdout == ""
    assert f"{p}:{line}:" in r.stderr, r.stderr
    assert words in r.stderr, r.stderr
    assert "panicked" not in r.stderr


def test_missing_file_and_bad_grid_exit_2(tmp_path):
    r = run_stokes("color", tmp_path / "nope.csv", check=False)
    assert r.returncode == 2 and "nope.csv" in r.stderr
    p = tmp_path / "ok.csv"
    p.write_text(GOOD_HEAD + "380,1\n780,1\n")
    for grid, words in (("780:380:5", "smaller than max_nm"), ("380:380:5", "smaller than max_nm"),
                        ("380:781:5", "whole number"), ("380:780", "MIN:MAX:STEP"), ("a:780:5", "not a number")):
        r = run_stokes("color", p, "--grid", grid, check=False)
        assert r.returncode == 2, (grid, r.stderr)
        assert words in r.stderr, (grid, r.stderr)
    # a spectrum with no light in 360-830 nm has no colour
    dark = tmp_path / "dark.csv"
    dark.write_text(GOOD_HEAD + "380,0\n780,0\n")
    r = run_stokes("color", dark, check=False)
    assert r.returncode == 2 and "no luminous power" in r.stderr


def test_partial_coverage_is_zero_extended_with_a_note(tmp_path):
    p = tmp_path / "band.csv"
    p.write_text(GOOD_HEAD + "500,1\n600,1\n")
    r = run_stokes("color", p, "--grid", "380:780:5")
    assert "taken as zero" in r.stderr and "covers 500–600 nm" in r.stderr, r.stderr
    import json
    out = json.loads(r.stdout)
    assert out["grid"] == {"min_nm": 380.0, "max_nm": 780.0, "bins": 81}


def test_coarse_grid_keeps_a_narrow_line(tmp_path):
    """A 1 nm-wide line (a triangle from 450.8 to 451.8 nm), resampled onto
    5 nm bins, lands entirely in the 450 nm bin (447.5-452.5 nm): its colour
    is then that of the CMFs averaged over that bin — computed here
    independently from colour-science's CIE 1931 table — and its LER is
    K_m times V averaged over the bin. (Point sampling at 450 and 455 nm would
    have seen nothing.)"""
    colour = pytest.importorskip("colour")
    p = tmp_path / "line.csv"
    p.write_text(GOOD_HEAD + "440,0\n450.8,0\n451.3,1\n451.8,0\n460,0\n")
    coarse = stokes_json("color", p, "--grid", "380:780:5")
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    t = np.linspace(447.5, 452.5, 5001)
    avg = [np.trapz(np.interp(t, cmfs.wavelengths, cmfs.values[:, k]), t) / 5.0 for k in range(3)]
    assert coarse["ler_lm_per_w"] == pytest.approx(683.002 * avg[1], rel=1e-6)
    assert coarse["x"] == pytest.approx(avg[0] / sum(avg), abs=1e-7)
    assert coarse["y"] == pytest.approx(avg[1] / sum(avg), abs=1e-7)
    # on a 1 nm grid the line splits 0.41 : 0.09 (of its area 0.5) between the
    # 451 nm (450.5-451.5) and 452 nm (451.5-452.5) bins
    fine = stokes_json("color", p, "--grid", "380:780:1")

    def v_avg(a, b):
        t = np.linspace(a, b, 2001)
        return np.trapz(np.interp(t, cmfs.wavelengths, cmfs.values[:, 1]), t) / (b - a)

    expected = 683.002 * (0.82 * v_avg(450.5, 451.5) + 0.18 * v_avg(451.5, 452.5))
    assert fine["ler_lm_per_w"] == pytest.approx(expected, rel=1e-6)
