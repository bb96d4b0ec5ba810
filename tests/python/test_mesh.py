"""Cross-checks of the mesh stage with trimesh (issue 4).

- `stokes mesh` PLYs load in trimesh watertight and consistently wound, with
  the analytic volume (pi r^2 h; spherical cap pi h (3 a^2 + h^2) / 6; box)
  within the faceting bound derived from the segment and ring counts;
- the trimesh mesher (pipelines/mesh_trimesh.py) writes the same contract:
  volume and per-tag areas agree with `stokes mesh` to 1e-6 relative, with
  the same --set / --concentration handling, and stokes reads its file.
"""
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from conftest import ROOT, run_stokes

SCENE = ROOT / "data" / "scenes" / "white-led.toml"
MESHER = ROOT / "pipelines" / "mesh_trimesh.py"
TAG_NAMES = ["cap_top", "cap_side", "cap_bottom", "die_top", "die_side", "die_bottom", "substrate", "surface"]


def load_bodies(path):
    """(cap trimesh, die trimesh or None, cap tags) from a stokes-mesh PLY."""
    m = trimesh.load(path, process=False)
    data = m.metadata["_ply_raw"]["face"]["data"]
    tags, body = np.asarray(data["tag"]).ravel(), np.asarray(data["body"]).ravel()
    parts = []
    for b in (0, 1):
        sel = np.nonzero(body == b)[0]
        if len(sel) == 0:
            parts.append((None, None))
            continue
        sub = m.submesh([sel], append=True)
        parts.append((sub, tags[sel]))
    return parts[0][0], parts[1][0], parts[0][1]


def area_by_tag(mesh, tags):
    a = mesh.area_faces
    return {TAG_NAMES[t]: float(a[tags == t].sum()) for t in np.unique(tags)}


def mesher(*args, check=True):
    p = subprocess.run([sys.executable, str(MESHER), *map(str, args)], capture_output=True, text=True)
    if check and p.returncode != 0:
        raise AssertionError(f"mesh_trimesh.py failed ({p.returncode}):\n{p.stderr}")
    return p


def deficit_bound(shape, r, h, n, rings):
    """Faceting bound: curved area x largest facet sagitta (see mesh.rs)."""
    alpha = 2 * math.pi / n
    if shape == "cylinder":
        return 2 * math.pi * r * h * r * (1 - math.cos(alpha / 2))
    big_r = (r * r + h * h) / (2 * h)
    beta = math.acos((big_r - h) / big_r) / rings
    delta = math.hypot(alpha / 2, beta / 2)
    return 2 * math.pi * big_r * h * big_r * (1 - math.cos(delta))


CASES = [
    # (label, --set list, shape, exact volume, r, h, segments, rings)
    ("cylinder", [], "cylinder", math.pi * 1.25**2 * 0.25, 1.25, 0.25, 256, 16),
    ("dome", ["cap.shape=dome", "cap.height_mm=0.5"], "dome", math.pi * 0.5 * (3 * 1.25**2 + 0.5**2) / 6, 1.25, 0.5, 256, 64),
    ("hemisphere", ["cap.shape=dome", "cap.height_mm=1.25", "cap.segments=128", "cap.rings=32"], "dome",
     2 / 3 * math.pi * 1.25**3, 1.25, 1.25, 128, 32),
    ("box", ["cap.shape=box", "cap.size_mm=[2.0, 1.5, 0.3]"], "box", 2.0 * 1.5 * 0.3, None, None, None, None),
]


def set_args(sets):
    out = []
    for s in sets:
        out += ["--set", s]
    return out


@pytest.mark.parametrize("label,sets,shape,exact,r,h,n,rings", CASES, ids=[c[0] for c in CASES])
def test_stokes_mesh_is_watertight_with_the_analytic_volume(tmp_path, label, sets, shape, exact, r, h, n, rings):
    out = tmp_path / "scene.ply"
    run_stokes("mesh", SCENE, "-o", out, *set_args(sets))
    cap, die, tags = load_bodies(out)
    for m in (cap, die):
        assert m.is_watertight and m.is_winding_consistent and m.volume > 0
    assert die.volume == pytest.approx(0.1, rel=1e-12)  # 1 x 1 mm, 0.1 mm thick
    if shape == "box":
        assert cap.volume == pytest.approx(exact, rel=1e-12)
        return
    deficit = exact - cap.volume
    bound = deficit_bound(shape, r, h, n, rings)
    assert 0 < deficit <= bound, f"{label}: deficit {deficit:.3e}, bound {bound:.3e}"
    if shape == "dome":
        assert "cap_side" not in area_by_tag(cap, tags)


@pytest.mark.parametrize("label,sets", [(c[0], c[1]) for c in CASES] + [("coarse", ["cap.segments=7", "cap.rings=3"])],
                         ids=[c[0] for c in CASES] + ["coarse"])
def test_trimesh_mesher_matches_stokes_mesh(tmp_path, label, sets):
    ours, theirs = tmp_path / "stokes.ply", tmp_path / "trimesh.ply"
    extra = [*set_args(sets), "--concentration", "0.05"]
    run_stokes("mesh", SCENE, "-o", ours, *extra)
    mesher(SCENE, "-o", theirs, *extra)
    a_cap, a_die, a_tags = load_bodies(ours)
    b_cap, b_die, b_tags = load_bodies(theirs)
    assert b_cap.is_watertight and b_cap.is_winding_consistent
    assert b_cap.volume == pytest.approx(a_cap.volume, rel=1e-6)
    assert b_die.volume == pytest.approx(a_die.volume, rel=1e-6)
    a_areas, b_areas = area_by_tag(a_cap, a_tags), area_by_tag(b_cap, b_tags)
    assert a_areas.keys() == b_areas.keys()
    for k in a_areas:
        assert b_areas[k] == pytest.approx(a_areas[k], rel=1e-6), k
    # stokes reads the trimesh mesher's file (as a user mesh) and finds it closed.
    again = tmp_path / "again.ply"
    p = run_stokes("mesh", SCENE, "-o", again, "--set", "cap.shape=mesh", "--set", f"cap.file={theirs}")
    c_cap, _, _ = load_bodies(again)
    assert c_cap.volume == pytest.approx(a_cap.volume, rel=1e-12)
    assert "error" not in p.stderr
    # Both declare the same exact shape (read back to the same numbers).
    def analytic(path):
        head = path.read_bytes().split(b"end_header")[0].decode()
        line = [l for l in head.splitlines() if l.startswith("comment analytic_cap")][0]
        words = line.split()[2:]
        return words[0], {k: tuple(float(x) for x in v.split(",")) for k, v in (w.split("=") for w in words[1:])}
    assert analytic(theirs) == analytic(ours) == analytic(again)


def test_trimesh_mesher_ascii_and_errors(tmp_path):
    out = tmp_path / "a.ply"
    mesher(SCENE, "-o", out, "--ascii", "--segments", "32", "--rings", "4")
    assert out.read_bytes().startswith(b"ply\nformat ascii 1.0\n")
    ours = tmp_path / "b.ply"
    run_stokes("mesh", SCENE, "-o", ours, "--segments", "32", "--rings", "4")
    assert load_bodies(out)[0].volume == pytest.approx(load_bodies(ours)[0].volume, rel=1e-12)
    p = mesher(SCENE, "-o", tmp_path / "c.ply", "--set", "cap.height_mm=-1", check=False)
    assert p.returncode == 2 and "cap.height_mm" in p.stderr
    assert not (tmp_path / "c.ply").exists()
    p = mesher(SCENE, "-o", tmp_path / "c.ply", "--set", "cap.components.5.volume_fraction=0.1", check=False)
    assert p.returncode == 2 and "out of range" in p.stderr
