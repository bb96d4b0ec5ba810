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
                       ("die.thickness_mm", "0.2")]:
        out = tmp_path / "refused.tally"
        p = run_stokes(*base, "--set", f"{key}={value}", "-o", out, check=False)
        assert p.returncode == 2, p.stderr
        assert key in p.stderr and "stokes mesh" in p.stderr, p.stderr
        assert not out.exists()
