"""The sweep on a real Slurm cluster: pipelines/slurm/sweep.sh through the
one-node cluster of pipelines/slurm/local-cluster.sh (munged, slurmctld and
slurmd from the distribution's packages; .ci/run installs and starts it).

- A 3-concentration × 3-shard sweep gives every merged tally byte-identical
  to the unsharded `stokes trace` of `make sweep` (same seed and photons),
  metrics and report equal to `make sweep`'s, and a layout `make analyze`
  and a second sweep.sh take as finished; a larger PHOTONS continues every
  shard to make's continued tallies.
- A 2 × 3 design study (PARAMS, concentration × cap.height_mm) × 2 shards:
  the array maps indices to (point, shard), every point's merged tally is
  byte-identical to `make sweep PARAMS=…`'s, and so is the report.
- A trace task whose job step is SIGKILLed mid-run requeues itself and
  continues its shard from the last checkpoint; a cancelled task cancels the
  chain, and sweep.sh run again submits only that shard, which continues too.
  The result is byte-identical to an unsharded local trace.

Skipped (with the reason on the summary line) only where Slurm is not
installed or the local cluster cannot start, e.g. not root.
"""
import json
import os
import re
import shutil
import subprocess
import sys
import time

import pytest

from conftest import ROOT, STOKES, run_stokes

SLURM = ROOT / "pipelines" / "slurm"
SCENE = ROOT / "data" / "scenes" / "white-led.toml"


def skip_loudly(why):
    msg = f"SLURM TESTS SKIPPED: {why}"
    print(f"\n{'!' * 72}\n{msg}\n{'!' * 72}", file=sys.stderr)
    pytest.skip(msg)


@pytest.fixture(scope="module")
def slurm_env():
    """The environment of the local cluster's commands; starts it if .ci/run did not."""
    state = os.environ.get("STOKES_SLURM_DIR", "/tmp/stokes-slurm")
    env = dict(os.environ, STOKES_SLURM_DIR=state, SLURM_CONF=f"{state}/slurm.conf")
    for k in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL"):
        env.pop(k, None)
    missing = [c for c in ("munged", "slurmctld", "slurmd", "sbatch") if shutil.which(c) is None]
    if missing:
        skip_loudly(f"{', '.join(missing)} not found; install with `apt-get install slurm-wlm munge` "
                    "(.ci/run does) to run the sweep on the local Slurm cluster")
    if os.geteuid() != 0:
        skip_loudly("the local Slurm cluster runs its daemons as root; run as root")
    was_running = subprocess.run([SLURM / "local-cluster.sh", "status"], env=env,
                                 capture_output=True).returncode == 0
    p = subprocess.run([SLURM / "local-cluster.sh", "start"], env=env, capture_output=True, text=True)
    if p.returncode != 0:
        skip_loudly(f"the local Slurm cluster did not start:\n{p.stdout}{p.stderr}")
    yield env
    if not was_running:
        subprocess.run([SLURM / "local-cluster.sh", "stop"], env=env, capture_output=True)


def sweep(env, out, *args, wait=True):
    p = subprocess.run([SLURM / "sweep.sh", f"OUT={out}", *args], cwd=ROOT, capture_output=True,
                       text=True, env=dict(env, WAIT="1" if wait else "0"), timeout=170)
    return p


def make_sweep(env, out, *args):
    p = subprocess.run(["make", "--no-print-directory", "sweep", f"OUT={out}", *args], cwd=ROOT,
                       capture_output=True, text=True, env=env)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-3000:]
    return p


def trace_tasks(stdout):
    """{array index: (concentration, shard, output file)} from sweep.sh's listing."""
    return {int(k): (c, s, f) for k, c, s, f in
            re.findall(r"task (\d+)\s+c(\d+) shard (\d+)/\d+ → (\S+)", stdout)}


def study_tasks(stdout):
    """{array index: (point, shard)} from sweep.sh's listing of a design study."""
    return {int(k): (p, s) for k, p, s in re.findall(r"task (\d+)\s+(\S+) shard (\d+)/\d+ → ", stdout)}


def array_id(stdout):
    m = re.search(r"job array (\d+):", stdout)
    assert m, stdout
    return m.group(1)


def metrics_without_timing(path):
    m = json.loads(path.read_text())
    m.pop("elapsed_s")
    return m


def squeue_ids(env, ids):
    p = subprocess.run(["squeue", "-h", "-o", "%i", "-j", ",".join(ids)], env=env,
                       capture_output=True, text=True)
    return p.stdout.split()


def wait_until(what, cond, timeout_s=90):
    t0 = time.time()
    while not cond():
        assert time.time() - t0 < timeout_s, f"timed out after {timeout_s} s waiting for {what}"
        time.sleep(0.2)


def job_state(env, job):
    p = subprocess.run(["scontrol", "-o", "show", "job", job], env=env, capture_output=True, text=True)
    m = re.search(r"JobState=(\w+)", p.stdout)
    return m.group(1) if m else None


def test_sweep_on_slurm_is_make_sweep_byte_for_byte(tmp_path, slurm_env):
    conc = "CONCENTRATIONS=0 10 20"
    made, slurm = tmp_path / "make", tmp_path / "slurm"
    make_sweep(slurm_env, made, conc, "PHOTONS=20000", "THREADS=1")
    p = sweep(slurm_env, slurm, conc, "PHOTONS=20000", "SHARDS=3", "PARTITION=debug", "TIME=10",
              "ACCOUNT=stokes")
    assert p.returncode == 0, p.stdout + p.stderr
    # PARTITION, TIME and ACCOUNT reach every job.
    for job in (slurm / "slurm" / "jobs").read_text().split():
        info = subprocess.run(["scontrol", "-o", "show", "job", job], env=slurm_env,
                              capture_output=True, text=True).stdout
        for field in ("Partition=debug", "TimeLimit=00:10:00", "Account=stokes"):
            assert field in info, (job, info)
    # It names every job and where each trace task's output goes, and says how the sweep ended.
    for job in ("prep    job", "job array", "merge   job", "report  job"):
        assert job in p.stdout, p.stdout
    tasks = trace_tasks(p.stdout)
    assert len(tasks) == 9, p.stdout
    assert {(c, s) for c, s, _ in tasks.values()} == {(c, s) for c in ("0", "10", "20") for s in "012"}
    for c, s, out_file in tasks.values():
        assert f"photons (shard {s}/3)" in open(out_file).read(), out_file
    assert "COMPLETED" in p.stdout
    assert (made / "report" / "table.txt").read_text().splitlines()[0] in p.stdout

    for c in ("0", "10", "20"):
        # The merge of the three shards is the unsharded trace of make sweep, byte for byte.
        assert (slurm / f"c{c}" / "scene.tally").read_bytes() == (made / f"c{c}" / "scene.tally").read_bytes(), c
        assert metrics_without_timing(slurm / f"c{c}" / "metrics.json") == \
            metrics_without_timing(made / f"c{c}" / "metrics.json"), c
    # Make's layout: the same files (c<P>/shards/ and slurm/ besides), the same report.
    def files(d):
        return {str(f.relative_to(d)) for f in d.rglob("*") if f.is_file()}
    assert files(made) <= files(slurm), files(made) - files(slurm)
    for f in sorted((made / "report").iterdir()):
        ours = (slurm / "report" / f.name).read_bytes()
        if f.name == "table.txt":  # its last line names the output directory
            ours = ours.replace(str(slurm).encode(), str(made).encode())
        assert ours == f.read_bytes(), f.name

    # Finished: sweep.sh submits nothing, and `make analyze` re-analyzes without tracing.
    p2 = sweep(slurm_env, slurm, conc, "PHOTONS=20000", "SHARDS=3")
    assert p2.returncode == 0 and "nothing submitted" in p2.stdout, p2.stdout + p2.stderr
    p3 = subprocess.run(["make", "--no-print-directory", "analyze", f"OUT={slurm}", conc, "PHOTONS=20000"],
                        cwd=ROOT, capture_output=True, text=True, env=slurm_env)
    assert p3.returncode == 0, p3.stderr[-3000:]
    assert "stokes analyze" in p3.stdout and "stokes trace" not in p3.stdout

    # A larger PHOTONS continues every shard, and the merge is make sweep's continued tally.
    make_sweep(slurm_env, made, conc, "PHOTONS=40000", "THREADS=1")
    p4 = sweep(slurm_env, slurm, conc, "PHOTONS=40000", "SHARDS=3")
    assert p4.returncode == 0, p4.stdout + p4.stderr
    more = trace_tasks(p4.stdout)
    assert len(more) == 9, p4.stdout
    for c, s, out_file in more.values():
        assert re.search(r"\([1-9]\d* before\)", open(out_file).read()), out_file
    for c in ("0", "10", "20"):
        assert (slurm / f"c{c}" / "scene.tally").read_bytes() == (made / f"c{c}" / "scene.tally").read_bytes(), c


def test_killed_trace_task_is_requeued_and_resumes_byte_identical(tmp_path, slurm_env):
    out = tmp_path / "k"
    # Shards of 10⁶ photons (several seconds each), checkpointed every second.
    # A far-field and spot blocks of its own (not make's defaults), so the
    # reference below is self-contained.
    farfield = ("--set", "farfield.theta_step_deg=10", "--set", "farfield.phi_bins=6")
    spot = ("--spot-blocks", "4")
    args = ("CONCENTRATIONS=20", "PHOTONS=3000000", "SHARDS=3", "FARFIELD=" + " ".join(farfield),
            "SPOT_BLOCKS=4", "TRACE_FLAGS=--checkpoint-s 1")
    p = sweep(slurm_env, out, *args, wait=False)
    assert p.returncode == 0, p.stdout + p.stderr
    arr, tasks = array_id(p.stdout), trace_tasks(p.stdout)
    report = re.search(r"report  job (\d+)", p.stdout).group(1)
    jobs = (out / "slurm" / "jobs").read_text().split()
    shard = {i: out / "c20" / "shards" / f"{i}of3.tally" for i in range(3)}

    # Task 0: SIGKILL its trace (the job step) once its first checkpoint is on disk.
    wait_until("shard 0's first checkpoint", lambda: shard[0].exists())
    subprocess.run(["scancel", "--signal=KILL", f"{arr}_0.0"], env=slurm_env, capture_output=True)
    # Task 1: cancel the whole task (a user's scancel): the chain after it is cancelled.
    wait_until("shard 1's first checkpoint", lambda: shard[1].exists())
    subprocess.run(["scancel", f"{arr}_1"], env=slurm_env, check=True)
    wait_until("the submission's jobs to end", lambda: not squeue_ids(slurm_env, jobs), timeout_s=150)
    assert job_state(slurm_env, report) == "CANCELLED"

    log0 = open(tasks[0][2]).read()
    assert "trace step ended by signal 9: requeueing" in log0 and "restart 1)" in log0, log0
    # stokes' progress lines (one per checkpoint, stderr not a terminal) are in the task's output.
    assert re.search(r"0of3\.tally: checkpoint, \d+ of \d+ photons of this run", log0), log0
    # The requeued task continued the checkpoint: it traced only the rest.
    before = re.search(r"the tally holds 1000000 photons \((\d+) before\)", log0)
    assert before and 0 < int(before.group(1)) < 1000000, log0
    run0 = json.loads((out / "c20" / "shards" / "0of3.tally.run.json").read_text())
    assert run0["photons_last_run"] == 1000000 - int(before.group(1))

    # Resubmitted, only the cancelled shard runs again, continuing its checkpoint.
    p2 = sweep(slurm_env, out, *args)
    assert p2.returncode == 0, p2.stdout + p2.stderr
    again = trace_tasks(p2.stdout)
    assert [(c, s) for c, s, _ in again.values()] == [("20", "1")], p2.stdout
    log1 = open(again[0][2]).read()
    assert re.search(r"the tally holds 1000000 photons \([1-9]\d* before\)", log1), log1

    ref = tmp_path / "ref.tally"
    run_stokes("trace", SCENE, "--concentration", "0.2", "--spectra", out / "scene.spectra",
               "--mesh", out / "scene.ply", "--photons", "3000000", "--threads", "0", *farfield, *spot,
               "-q", "-o", ref)
    assert (out / "c20" / "scene.tally").read_bytes() == ref.read_bytes()


def test_design_study_on_slurm_is_make_sweep_byte_for_byte(tmp_path, slurm_env):
    params = "PARAMS=concentration=0.08,0.12 cap.height_mm=0.2,0.25,0.3"
    made, slurm = tmp_path / "make", tmp_path / "slurm"
    make_sweep(slurm_env, made, params, "PHOTONS=20000", "THREADS=1")
    p = sweep(slurm_env, slurm, params, "PHOTONS=20000", "SHARDS=2")
    assert p.returncode == 0, p.stdout + p.stderr
    points = [f"concentration-{f}_cap.height_mm-{h}" for f in ("0.08", "0.12") for h in ("0.2", "0.25", "0.3")]
    tasks = study_tasks(p.stdout)
    assert sorted(tasks.values()) == sorted((pt, s) for pt in points for s in "01"), p.stdout
    for pt in points:
        assert (slurm / pt / "scene.tally").read_bytes() == (made / pt / "scene.tally").read_bytes(), pt
        assert metrics_without_timing(slurm / pt / "metrics.json") == \
            metrics_without_timing(made / pt / "metrics.json"), pt
    for name in ("sweep.csv", "optimum.json"):
        assert (slurm / "report" / name).read_bytes() == (made / "report" / name).read_bytes(), name
    table = (made / "report" / "table.txt").read_text()
    assert all(any(line.startswith(pt + " ") for line in table.splitlines()) for pt in points), table
    assert "best run: " in table and "`volume_fraction` has 2" in table, table
    # Finished: a second submission submits nothing.
    p2 = sweep(slurm_env, slurm, params, "PHOTONS=20000", "SHARDS=2")
    assert p2.returncode == 0 and "nothing submitted" in p2.stdout, p2.stdout + p2.stderr
