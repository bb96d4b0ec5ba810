"""`stokes analyze` / `stokes report` cross-checks in Python:
- metrics.json has every key of docs/reference.md (nested groups, dotted bucket keys);
- d of the central zone equals d computed independently with colour-science
  from the tally's raw central-zone spectrum (read with numpy from the
  documented tally layout) -> XYZ (CIE 1931 2 deg) -> linear sRGB -> d;
- spectra.csv integrates back to the bucket fractions;
- a foreign or damaged tally gets a clear error and exit status 2.
A synthetic tally (`--write-synthetic-tally`) stands in for transport."""
import csv
import json

import colour
import numpy as np
import pytest

from conftest import run_stokes

SPEC_KEYS = {
    "": ["photons", "mode", "elapsed_s", "buckets", "center", "top", "power", "events"],
    "buckets": [k + s for k in ["exit.top", "exit.side", "exit.bottom", "absorbed.die",
                                "absorbed.substrate", "absorbed.medium", "truncated"]
                for s in ["", "_stderr"]],
    "center": ["R", "G", "B", "W", "d", "d_stderr"],
    "top": ["X", "Y", "Z", "x", "y", "u_prime", "v_prime", "cct_k", "duv", "radiant_w", "luminous_lm"],
    "power": ["in_w", "out_w", "stokes_loss_w"],
    "events": ["scatter", "fluoresce", "interface", "total"],
}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("an")
    run_stokes("analyze", "--write-synthetic-tally", d / "s.tally", "--synthetic-pixels", 16,
               "--synthetic-photons", 100000, "--synthetic-blue-fraction", 0.25)
    p = run_stokes("analyze", d / "s.tally", "-o", d / "out")
    return d, p.stdout


def test_metrics_has_every_spec_key(run):
    d, stdout = run
    m = json.loads((d / "out" / "metrics.json").read_text())
    for group, keys in SPEC_KEYS.items():
        obj = m[group] if group else m
        for k in keys:
            assert k in obj, f"metrics.json lacks {group}.{k}"
    for group in ["center", "top"]:
        for k in SPEC_KEYS[group]:
            if k not in ("W", "d", "d_stderr"):
                assert k + "_stderr" in m[group] or group == "center", (group, k)
    assert abs(sum(m["buckets"][k] for k in SPEC_KEYS["buckets"] if not k.endswith("_stderr")) - 1) < 1e-12
    assert m["photons"] == 100000 and m["mode"] == "mono"
    assert m["events"]["total"] == m["events"]["scatter"] + m["events"]["fluoresce"] + m["events"]["interface"]
    assert "d" in stdout and "CCT" in stdout


def raw_center_spectrum(tally_path):
    """Central-zone photons per bin from the documented tally layout
    (trace::tally_file `# Format`): totals block at offset T, after
    photons, buckets[7], events[3] and the three face spectra."""
    raw = tally_path.read_bytes()
    assert raw[:8] == b"STOKESTL"
    n, p, a, nb, photons, T = (int(v) for v in np.frombuffer(raw, "<u8", count=6, offset=16))
    off = T + 8 * (11 + 3 * n)
    center = np.frombuffer(raw, "<u8", count=n, offset=off).astype(np.float64) / 2.0**32
    return center, photons


def test_d_matches_colour_science(run):
    d, _ = run
    m = json.loads((d / "out" / "metrics.json").read_text())
    wl = np.array([float(r["wavelength_nm"]) for r in csv.DictReader(open(d / "out" / "spectra.csv"))])
    center, photons = raw_center_spectrum(d / "s.tally")
    assert len(center) == len(wl) and photons == m["photons"]
    # Power per bin (relative): photons x hc/lambda. Bins: centres wl, edges at midpoints, half end bins.
    edges = np.concatenate([[wl[0]], 0.5 * (wl[1:] + wl[:-1]), [wl[-1]]])
    power = center / wl
    # Bin averages of colour-science's CIE 1931 2 deg CMFs (1 nm table, linear
    # interpolation, trapezoid over 2001 points per bin): X = sum_k P_k xbar_k.
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    avg = np.zeros((len(wl), 3))
    for i, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
        xs = np.linspace(a, b, 2001)
        for j in range(3):
            avg[i, j] = np.trapezoid(np.interp(xs, cmfs.wavelengths, cmfs.values[:, j]), xs) / (b - a)
    xyz = power @ avg
    rgb = colour.XYZ_to_RGB(xyz, colour.RGB_COLOURSPACES["sRGB"], apply_cctf_encoding=False)
    w = rgb.mean()
    d_cs = np.sqrt(((rgb - w) ** 2).sum()) / w
    assert m["center"]["d"] == pytest.approx(d_cs, rel=1e-3), (m["center"]["d"], d_cs)
    x, y = colour.XYZ_to_xy(xyz)
    assert m["center"]["x"] == pytest.approx(x, abs=2e-4)
    assert m["center"]["y"] == pytest.approx(y, abs=2e-4)
    assert 0 < m["center"]["d_stderr"] < 0.2 * m["center"]["d"]


def test_spectra_csv_integrates_to_buckets(run):
    d, _ = run
    m = json.loads((d / "out" / "metrics.json").read_text())
    rows = list(csv.DictReader(open(d / "out" / "spectra.csv")))
    # the photon columns stay first (a contract); the power columns follow
    assert list(rows[0].keys())[:4] == ["wavelength_nm", "top", "side", "bottom"]
    assert list(rows[0].keys())[4:] == ["top_w_per_nm", "side_w_per_nm", "bottom_w_per_nm"]
    wl = np.array([float(r["wavelength_nm"]) for r in rows])
    edges = np.concatenate([[wl[0]], 0.5 * (wl[1:] + wl[:-1]), [wl[-1]]])
    for face in ["top", "side", "bottom"]:
        per_nm = np.array([float(r[face]) for r in rows])
        assert (per_nm * np.diff(edges)).sum() == pytest.approx(m["buckets"]["exit." + face], rel=1e-6)


def test_foreign_and_damaged_tallies_exit_2(tmp_path):
    foreign = tmp_path / "foreign.tally"
    foreign.write_bytes(b"PK\x03\x04 this is a zip file, not a tally" * 4)
    p = run_stokes("analyze", foreign, "-o", tmp_path / "o1", check=False)
    assert p.returncode == 2 and "not a stokes tally" in p.stderr and "foreign.tally" in p.stderr
    good = tmp_path / "s.tally"
    run_stokes("analyze", "--write-synthetic-tally", good, "--synthetic-pixels", 4, "--synthetic-photons", 2000)
    raw = bytearray(good.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    bad = tmp_path / "damaged.tally"
    bad.write_bytes(bytes(raw))
    p = run_stokes("analyze", bad, "-o", tmp_path / "o2", check=False)
    assert p.returncode == 2 and "damaged" in p.stderr.lower(), p.stderr
    assert not (tmp_path / "o2" / "metrics.json").exists()
    cut = tmp_path / "cut.tally"
    cut.write_bytes(good.read_bytes()[:1000])
    p = run_stokes("analyze", cut, "-o", tmp_path / "o3", check=False)
    assert p.returncode == 2 and "truncated" in p.stderr.lower(), p.stderr
    # Another format version: bytes 8..12 hold the version.
    raw = bytearray(good.read_bytes())
    raw[8:12] = (99).to_bytes(4, "little")
    other = tmp_path / "v99.tally"
    other.write_bytes(bytes(raw))
    p = run_stokes("analyze", other, "-o", tmp_path / "o4", check=False)
    assert p.returncode == 2 and "99" in p.stderr and "version" in p.stderr, p.stderr
