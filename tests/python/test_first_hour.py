"""A new user's first hour, scripted: the README's `make sweep` (small), a
run of an example scene, `stokes color` on the run's own spectrum,
`stokes optimize`, `stokes report`, and Ctrl-C with resume. Each step checks
what it printed and what it wrote, not only that it ran.
"""
import json
import os
import signal
import subprocess
import time

from conftest import ROOT, STOKES, run_stokes


def load(path):
    with open(path) as f:
        return json.load(f)


def test_make_sweep_writes_the_study_and_prints_its_table(tmp_path):
    out = tmp_path / "sweep"
    p = subprocess.run(
        ["make", "--no-print-directory", "sweep", "CONCENTRATIONS=0 10 20", "PHOTONS=20000",
         f"OUT={out}", "THREADS=1"],
        cwd=ROOT, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr[-3000:]
    rows = (out / "report" / "sweep.csv").read_text().strip().splitlines()
    assert len(rows) == 4, rows  # header + three concentrations
    # The table printed by `make sweep` is report/table.txt, one line per run.
    table = (out / "report" / "table.txt").read_text()
    assert table.strip() in p.stdout
    for c in ("0", "10", "20"):
        m = load(out / f"c{c}" / "metrics.json")
        assert m["photons"] >= 20000
        assert abs(sum(v for k, v in m["buckets"].items() if not k.endswith("_stderr") and k != "sum") - 1) < 1e-12
        assert abs(m["volume_fraction"] - int(c) / 100) < 1e-12
    # Blue at 0 %, far more converted (yellow) light at 20 %: d and x move as the paper says.
    m0, m20 = load(out / "c0" / "metrics.json"), load(out / "c20" / "metrics.json")
    assert m0["top"]["x"] < 0.2 < m20["top"]["x"]
    # A second `make sweep` finds everything up to date and traces nothing.
    p2 = subprocess.run(
        ["make", "--no-print-directory", "sweep", "CONCENTRATIONS=0 10 20", "PHOTONS=20000",
         f"OUT={out}", "THREADS=1"],
        cwd=ROOT, capture_output=True, text=True)
    assert p2.returncode == 0, p2.stderr[-3000:]
    assert "stokes trace" not in p2.stdout and "trace" not in p2.stderr


def test_run_an_example_then_color_its_own_spectrum(tmp_path):
    scene = ROOT / "data" / "scenes" / "examples"
    examples = sorted(scene.glob("*.toml"))
    assert examples, "no example scenes"
    out = tmp_path / "one"
    p = run_stokes("run", ROOT / "data" / "scenes" / "white-led.toml", "-o", out,
                   "--photons", "20000", "--concentration", "0.12", "--threads", "1")
    m = load(out / "metrics.json")
    # The summary names what it measured, with units.
    assert "lm" in p.stdout and "d" in p.stdout
    c = json.loads(run_stokes("color", out / "spectra.csv", "--column", "top_w_per_nm").stdout)
    assert abs(c["x"] - m["top"]["x"]) < 1e-6 and abs(c["y"] - m["top"]["y"]) < 1e-6
    assert abs(c["cct_k"] / m["top"]["cct_k"] - 1) < 1e-6
    # The photon column without a unit is refused: the user must say which it is.
    bad = run_stokes("color", out / "spectra.csv", "--column", "top", check=False)
    assert bad.returncode == 2 and "--unit" in bad.stderr


def test_optimize_gives_one_answer_with_its_seed(tmp_path):
    out = tmp_path / "opt"
    p = run_stokes("optimize", ROOT / "data" / "scenes" / "white-led.toml",
                   "--param", "concentration", "--range", "0.06..0.18",
                   "--photons", "20000", "--threads", "1", "-o", out)
    doc = load(out / "optimize.json")
    assert doc["seed"] is not None
    # The table is for people: stdout is not the JSON unless --json is given.
    assert not p.stdout.lstrip().startswith("{")
    assert (out / "optimize.json").exists()
    # Only the best evaluation keeps its tally.
    tallies = list(out.glob("eval-*/scene.tally"))
    assert len(tallies) == 1, tallies


def test_report_refuses_to_mix_modes(tmp_path):
    scene = ROOT / "data" / "scenes" / "white-led.toml"
    a, b = tmp_path / "mono", tmp_path / "poly"
    run_stokes("run", scene, "-o", a, "--photons", "4000", "--threads", "1", "-q")
    run_stokes("run", scene, "-o", b, "--photons", "400", "--threads", "1", "-q", "--mode", "poly")
    p = run_stokes("report", a, b, "-o", tmp_path / "rep", check=False)
    assert p.returncode == 2 and "mode" in p.stderr
    assert not (tmp_path / "rep" / "sweep.csv").exists()


def test_ctrl_c_saves_and_a_rerun_resumes_to_the_same_bytes(tmp_path):
    scene = ROOT / "data" / "scenes" / "white-led.toml"
    d = tmp_path
    run_stokes("spectra", scene, "-o", d / "s.spectra")
    run_stokes("mesh", scene, "-o", d / "s.ply")
    args = ["trace", scene, "--spectra", d / "s.spectra", "--mesh", d / "s.ply",
            "--photons", "2000000", "--threads", "1", "--batch-photons", "10000"]
    proc = subprocess.Popen([STOKES, *map(str, args), "-o", str(d / "a.tally")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # Wait until the trace is under way (its lock exists), then interrupt.
    deadline = time.time() + 60
    while not (d / "a.tally.lock").exists() and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in err
    # Saved before the command returned, and the lock released.
    assert (d / "a.tally").exists() and not (d / "a.tally.lock").exists()
    # The same command again continues the tally; the result is byte for
    # byte an uninterrupted run's.
    run_stokes(*args, "-o", d / "a.tally", "-q")
    run_stokes(*args, "-o", d / "b.tally", "-q")
    assert (d / "a.tally").read_bytes() == (d / "b.tally").read_bytes()
