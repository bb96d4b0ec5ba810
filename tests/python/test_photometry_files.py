"""farfield.ies and farfield.ldt read back by an independent reader.

luxpy (pinned in pipelines/requirements.txt) parses IES LM-63 and EULUMDAT
with its own code (luxpy.toolboxes.iolidfiles.read_lamp_data) and integrates
a candela table to lumens with its own trapezoid rule
(luminous_intensity_to_luminous_flux). On the reference scene, with the
far-field both over φ (24 bins) and folded into rings, the flux read back
from each file must equal top.luminous_lm + the side and bottom flux within
0.5 %; the side and bottom lumens come from spectra.csv and colour-science's
CIE 1924 V(λ), not from stokes' own photometry.

luxpy's IES reader knows LM-63 up to the 2002 edition: on a 2019 file it
says (verbosity 1) that the first line names no version it knows and that the
second number of the ballast line is not the 2002 "future use" 1. Both are
the 2019 edition's own changes (the line `IES:LM-63-2019` and the file
generation type 1.00010 in that field); any other message, or any Python
warning while reading, fails the test."""
import contextlib
import csv
import io
import json
import warnings

import colour
import numpy as np
import pytest

import luxpy.toolboxes.iolidfiles as iolid
from conftest import ROOT, run_stokes

# What luxpy says of a correct LM-63-2019 file (see the module docstring).
LM63_2019_NOTES = {
    "INFO: IES file does not specify any version",
    "INFO: Invalid future use field",
}
K_M = 683.002  # lm/W, as in docs/physics.md


@pytest.fixture(scope="module", params=[24, 1], ids=["phi24", "folded"])
def run(request, tmp_path_factory):
    d = tmp_path_factory.mktemp(f"ff{request.param}")
    run_stokes("run", ROOT / "data" / "scenes" / "white-led.toml", "-o", d / "out",
               "--photons", 100000, "--set", "farfield.theta_step_deg=5",
               "--set", f"farfield.phi_bins={request.param}")
    return d / "out", request.param


def read_lid(path):
    """luxpy's parse with its messages and warnings captured."""
    out = io.StringIO()
    with warnings.catch_warnings(record=True) as caught, contextlib.redirect_stdout(out):
        warnings.simplefilter("always")
        lid = iolid.read_lamp_data(str(path), verbosity=1, normalize=None)
    msgs = {ln.strip() for ln in out.getvalue().splitlines() if ln.strip()}
    return lid, msgs, [str(w.message) for w in caught]


def flux_lm(lid, scale):
    """luxpy's integral of the completed candela map (cd · scale)."""
    m = lid["map"]
    candela = m["values"] * lid["intensity"] * scale
    return iolid.luminous_intensity_to_luminous_flux(m["phis"], m["thetas"], candela)


def all_faces_lm(out):
    """top.luminous_lm + side + bottom lumens (spectra.csv x V(lambda))."""
    metrics = json.loads((out / "metrics.json").read_text())
    rows = list(csv.DictReader((out / "spectra.csv").open()))
    lam = np.array([float(r["wavelength_nm"]) for r in rows])
    step = np.gradient(lam)
    v = colour.SDS_LEFS["CIE 1924 Photopic Standard Observer"]
    v_lam = np.array([v[x] for x in lam])
    p_in = metrics["power"]["in_w"]
    side_bottom = sum(
        K_M * p_in * np.sum(np.array([float(r[c]) for r in rows]) * v_lam * step)
        for c in ["side_w_per_nm", "bottom_w_per_nm"])
    return metrics["top"]["luminous_lm"] + side_bottom, metrics


def test_ies_flux_read_back_by_luxpy(run):
    out, phi_bins = run
    lid, msgs, warns = read_lid(out / "farfield.ies")
    assert warns == []
    assert msgs <= LM63_2019_NOTES, msgs
    assert lid["photometric_type"] == 1 and lid["units_type"] == 2
    assert lid["lumens_per_lamp"] == -1 and lid["candela_mult"] == 1
    assert lid["lamp_cone_type"] == "TYPE180"
    assert str(lid["lamp_h_type"]) == "TYPE360"
    assert lid["h_angles_num"] == (1 if phi_bins == 1 else phi_bins + 1)
    assert np.all(np.diff(lid["v_angs"]) > 0)
    want, _ = all_faces_lm(out)
    got = flux_lm(lid, 1.0)
    assert abs(got / want - 1) < 0.005, (got, want)


def test_ldt_flux_read_back_by_luxpy(run):
    out, phi_bins = run
    lid, msgs, warns = read_lid(out / "farfield.ldt")
    assert warns == [] and msgs == set()
    folded = phi_bins == 1
    assert lid["Isym"][0] == (1 if folded else 0)
    assert lid["Ityp"] == ("point source with symm. around vert. axis" if folded
                           else "point source with other symm.")
    assert lid["Mc"] == (1 if folded else phi_bins)
    assert lid["Ng"] == len(lid["v_angs"]) and lid["v_angs"][0] == 0 and lid["v_angs"][-1] == 180
    assert lid["candela_mult"] == 1 and lid["lamps_num"] == 1
    want, metrics = all_faces_lm(out)
    # cd per 1000 lm of the lamp flux, which is the far-field's whole flux
    got = flux_lm(lid, lid["tflux"] / 1000.0)
    assert abs(got / want - 1) < 0.005, (got, want)
    assert abs(lid["tflux"] / metrics["total"]["luminous_lm"] - 1) < 1e-6


def rings(out):
    rows = list(csv.DictReader((out / "color_over_angle.csv").open()))
    return [{k: float(v) if v else float("nan") for k, v in r.items()} for r in rows]


def test_the_reference_scene_shows_the_yellow_ring_with_error_bars(run):
    """Done-means 4 of issue 13: on the reference scene (12 %, the optimum
    of d) the forward light turns yellow with θ. The ring colour is read from
    color_over_angle.csv with its standard errors (batch means, delta
    method): the forward ring nearest the horizon that still has 10 % of the
    peak intensity (`included`) against the ring on the axis. Its v′ (the
    yellow direction in u′v′) and its Δu′v′ from the on-axis colour both
    exceed the on-axis value by more than 3 combined standard errors.
    (The `delta_uv` column is measured from the flux-weighted mean of all
    included rings, back hemisphere too, which is yellower than the axis: it
    falls from the axis to about 60° and rises again towards 90°.)"""
    out, _ = run
    r = rings(out)
    axis = r[0]
    forward = [x for x in r if x["theta_max_deg"] <= 90 and x["included"] == 1]
    edge = forward[-1]
    assert edge["theta_min_deg"] >= 70, edge
    dv = edge["v_prime"] - axis["v_prime"]
    sv = np.hypot(edge["v_prime_stderr"], axis["v_prime_stderr"])
    assert dv > 3 * sv, (dv, sv)
    du = edge["u_prime"] - axis["u_prime"]
    d = np.hypot(du, dv)
    # delta method for the distance; the two rings are independent estimates
    sd = np.sqrt((du * np.hypot(edge["u_prime_stderr"], axis["u_prime_stderr"])) ** 2
                 + (dv * sv) ** 2) / d
    assert d > 3 * sd, (d, sd)
    # and every stderr column is finite and positive on the forward rings
    for x in forward:
        assert x["delta_uv_stderr"] > 0 and x["v_prime_stderr"] > 0
