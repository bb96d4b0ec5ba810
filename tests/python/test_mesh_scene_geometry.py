"""The trimesh mesher records the scene geometry like `stokes mesh` (issue 10):
`stokes trace` accepts its PLY for the scene it was made from and refuses it,
naming the key, for a scene with another geometry.
"""
import subprocess
import sys

from conftest import ROOT, run_stokes

SCENES = ROOT / "data" / "scenes"
MESHER = ROOT / "pipelines" / "mesh_trimesh.py"


def test_trace_accepts_the_trimesh_ply_of_its_scene_and_refuses_another(tmp_path):
    scene = SCENES / "white-led.toml"
    spectra, ply = tmp_path / "s.spectra", tmp_path / "t.ply"
    run_stokes("spectra", scene, "-o", spectra)
    p = subprocess.run([sys.executable, str(MESHER), str(scene), "-o", str(ply), "--segments", "32", "--rings", "4"],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    header = ply.read_bytes().split(b"end_header")[0].decode()
    assert "comment scene_geometry cap.shape=cylinder" in header
    base = ["trace", scene, "--spectra", spectra, "--mesh", ply, "--photons", "64"]
    for geometry in ("auto", "mesh"):
        run_stokes(*base, "--geometry", geometry, "-o", tmp_path / f"{geometry}.tally")
    for key, value in [("cap.gap_mm", "0.01"), ("cap.radius_mm", "1.0"), ("cap.segments", "64"),
                       ("die.thickness_mm", "0.002")]:  # a box die under the 5 µm gap: the PLY's die is flat
        out = tmp_path / "refused.tally"
        p = run_stokes(*base, "--set", f"{key}={value}", "-o", out, check=False)
        assert p.returncode == 2, p.stderr
        assert key in p.stderr and "stokes mesh" in p.stderr, p.stderr
        assert not out.exists()


# --- the reflector cup (issue 12): body 2, an open surface -----------------

import json  # noqa: E402
import math  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import trimesh  # noqa: E402

CUP = SCENES / "cup-led.toml"
CAP, DIE, CUP_BODY = 0, 1, 2
TAG_NAMES = ["cap_top", "cap_side", "cap_bottom", "die_top", "die_side", "die_bottom", "substrate", "surface",
             "reflector_wall"]


def bodies(path):
    """{body: (trimesh, tags)} of a stokes-mesh PLY."""
    m = trimesh.load(path, process=False)
    data = m.metadata["_ply_raw"]["face"]["data"]
    tags, body = np.asarray(data["tag"]).ravel(), np.asarray(data["body"]).ravel()
    out = {}
    for b in np.unique(body):
        sel = np.nonzero(body == b)[0]
        out[int(b)] = (m.submesh([sel], append=True), tags[sel])
    return out


def areas(mesh, tags):
    return {TAG_NAMES[t]: float(mesh.area_faces[tags == t].sum()) for t in np.unique(tags)}


def closed_cup(cup, height):
    """The cup's surface closed by the opening disk (z = height) and the die's footprint (z = 0), written
    here from trimesh's boundary edges: a fan from the axis over every edge used by one face, wound against
    it (so the lids continue the cup's inward orientation), then turned outward."""
    edges = cup.edges  # directed, per face
    unique = trimesh.grouping.group_rows(cup.edges_sorted, require_count=1)
    verts = np.vstack([cup.vertices, [[0.0, 0.0, height], [0.0, 0.0, 0.0]]])
    top, bottom = len(cup.vertices), len(cup.vertices) + 1
    lids = []
    for a, b in edges[unique]:
        z = cup.vertices[a][2]
        assert abs(z - height) < 1e-12 or abs(z) < 1e-12, f"a boundary edge at z = {z}: a hole in the cup"
        lids.append((b, a, top if abs(z - height) < 1e-12 else bottom))
    closed = trimesh.Trimesh(vertices=verts, faces=np.vstack([cup.faces, lids]), process=False, validate=False)
    closed.invert()
    return closed


def polygon_frustum_volume(r0, r1, h, n):
    area = lambda r: 0.5 * n * r * r * math.sin(2 * math.pi / n)
    a0, a1 = area(r0), area(r1)
    return h / 3 * (a0 + a1 + math.sqrt(a0 * a1))


@pytest.mark.parametrize("sets,segments", [([], 256), (["--set", "die.size_mm=[1.2, 0.4]", "--set", "source.size_mm=[1.2, 0.4]",
                                            "--set", "cap.segments=100"], 100),
                                           (["--set", "cap.segments=8"], 8)])
def test_cup_body_is_open_and_closes_watertight_in_trimesh_like_stokes_mesh(tmp_path, sets, segments):
    ours, theirs = tmp_path / "ours.ply", tmp_path / "theirs.ply"
    printed = run_stokes("mesh", CUP, "-o", ours, *sets).stdout
    p = subprocess.run([sys.executable, str(MESHER), str(CUP), "-o", str(theirs), *sets],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    a, b = bodies(ours), bodies(theirs)
    assert sorted(a) == sorted(b) == [CAP, DIE, CUP_BODY]
    for which in (a, b):
        for body in (CAP, DIE):
            m = which[body][0]
            assert m.is_watertight and m.is_winding_consistent and m.volume > 0, body
        cup, tags = which[CUP_BODY]
        assert not cup.is_watertight  # an open surface, not a volume
        assert set(np.unique(tags)) == {6, 8}  # substrate, reflector_wall
        closed = closed_cup(cup, 0.4)
        assert closed.is_watertight and closed.is_winding_consistent and closed.volume > 0
        assert closed.volume == pytest.approx(polygon_frustum_volume(1.25, 1.6, 0.4, segments), rel=1e-9)
    # trimesh's volumes and areas of the two files agree, and with what stokes mesh printed.
    for body in (CAP, DIE, CUP_BODY):
        ma, mb = a[body][0], b[body][0]
        va, vb = (closed_cup(ma, 0.4).volume, closed_cup(mb, 0.4).volume) if body == CUP_BODY else (ma.volume,
                                                                                                     mb.volume)
        assert vb == pytest.approx(va, rel=1e-6), body
        aa, ab = areas(*a[body]), areas(*b[body])
        assert aa.keys() == ab.keys()
        for k in aa:
            assert ab[k] == pytest.approx(aa[k], rel=1e-6), (body, k)
    cup_line = next(l for l in printed.splitlines() if l.startswith("cup:"))
    enclosed = float(cup_line.split("encloses ")[1].split()[0])
    assert closed_cup(a[CUP_BODY][0], 0.4).volume == pytest.approx(enclosed, rel=1e-6)
    for tag, area in areas(*a[CUP_BODY]).items():
        printed_area = next(float(l.split()[1]) for l in printed.splitlines() if l.split()[:1] == [tag])
        assert area == pytest.approx(printed_area, rel=1e-6), tag


def test_trace_traces_the_trimesh_cup_and_refuses_a_ply_without_it(tmp_path):
    """`stokes trace --geometry mesh` traces the trimesh mesher's cup (the wall from its triangles) and gets
    the buckets of `stokes mesh`'s PLY within their binomial errors (|z| < 4: 8 buckets, family rate 1e-3);
    a PLY of the scene without body 2 is refused with the fix."""
    spectra, theirs, ours = tmp_path / "s.spectra", tmp_path / "theirs.ply", tmp_path / "ours.ply"
    run_stokes("spectra", CUP, "-o", spectra)
    p = subprocess.run([sys.executable, str(MESHER), str(CUP), "-o", str(theirs), "--segments", "64"],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    run_stokes("mesh", CUP, "-o", ours, "--segments", "64")
    n = 8000
    metrics = []
    for ply, seed in ((theirs, 5), (ours, 6)):
        tally = tmp_path / f"{ply.stem}.tally"
        run_stokes("trace", CUP, "--spectra", spectra, "--mesh", ply, "--geometry", "mesh", "--photons", n,
                   "--seed", seed, "-o", tally)
        out = tmp_path / ply.stem
        run_stokes("analyze", tally, "-o", out)
        metrics.append(json.loads((out / "metrics.json").read_text())["buckets"])
    names = ["exit.top", "exit.side", "exit.bottom", "absorbed.die", "absorbed.substrate", "absorbed.medium",
             "absorbed.reflector", "truncated"]
    for k in names:
        (x, sx), (y, sy) = ((m[k], m[k + "_stderr"]) for m in metrics)
        sigma = max(math.hypot(sx, sy), 1.0 / n)
        assert abs(x - y) / sigma < 4.0, (k, x, y, sigma)
    # Without body 2 (as a PLY written before the cup was meshed): the mesher's own parts, no cup.
    old = tmp_path / "old.ply"
    p = subprocess.run([sys.executable, "-c", f"""
import sys; sys.path.insert(0, {str(MESHER.parent)!r})
import tomllib, mesh_trimesh as mt
scene = tomllib.load(open({str(CUP)!r}, "rb"))
cap = mt.mesh_cap(scene["cap"], "s", 64, 16); die = mt.mesh_die(scene["die"], "s")
words = mt.scene_geometry_words(scene, 64, 16)
data = mt.ply_bytes([(mt.to_trimesh(cap, "cap"), cap.t, 0), (mt.to_trimesh(die, "die"), die.t, 1)], False, "t",
                    mt.analytic_words(scene["cap"]), words)
open({str(old)!r}, "wb").write(data)
"""], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    tally = tmp_path / "refused.tally"
    p = run_stokes("trace", CUP, "--spectra", spectra, "--mesh", old, "--geometry", "mesh", "--photons", 64,
                   "-o", tally, check=False)
    assert p.returncode == 2, p.stderr
    assert "no cup mesh (body 2" in p.stderr and "stokes mesh" in p.stderr, p.stderr
    assert not tally.exists()
