"""A calibration on a real Dask cluster: a scheduler and two workers started on 127.0.0.1 with the
commands docs/calibration.md gives, the calibration run through ``yadeext calibrate --scheduler
tcp://127.0.0.1:PORT``, and one worker killed (SIGKILL of its whole process group: nanny and
worker) while runs are in flight. Expected: the calibration still finishes (exit 0, calibration.json
written), the runs on the dead worker are run again on the other one, and every run that had
finished before the kill is still in the cache, unchanged (no finished run lost).

Tiny DEM runs (251-sphere cylinder lift, 5 d_max tube, ~4 s each on one core), 6 runs in all:
~1 min on 2 cores."""
import csv
import json
import os
import signal
import socket
import subprocess
import sys
import time

import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
PYTHON = sys.executable  # the venv's interpreter: workers must import this yadeext

STUDY = """
[study]
name = "distributed_check"
data = "data.csv"

[tests.cylinder_lift]
file = "{root}/studies/repose/cylinder_lift_hematite_friable.toml"
overrides = {{ rig = {{ inner_diameter_dmax = 5.0, lift_speed_m_s = 0.2 }}, run = {{ threads = 1, max_fill_s = 3.0, max_settle_s = 3.0 }} }}

[parameters.friction]
range = [0.3, 1.0]
sets = ["interaction.particle_particle.friction_static", "interaction.particle_particle.friction_dynamic"]

[calibration]
design = "sobol"
initial_runs = 4
max_runs = 6
batch_size = 2
noise_floor = 1.0
seed = 1
verify_packings = 1
"""


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start(cmd, log, env):
    return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env, cwd=ROOT, start_new_session=True)


def _stop(p):
    if p.poll() is None:
        os.killpg(p.pid, signal.SIGKILL)
    p.wait(timeout=30)


def _finished_runs(out):
    """{run key: its cached summary} of every run the driver has stored. A worker's own result.json is a
    run still being finished (simulate adds its code digest after run_test wrote it) until the driver's
    RunCache.put adds the run key: only files with the key count."""
    from yadeext.calibration.executor import RunCache
    cache = RunCache(out / "runs")
    got = {}
    for k in cache.keys():
        try:
            with open(os.path.join(cache.run_dir(k), "result.json")) as f:
                stored = json.load(f).get("run_key") == k
        except (OSError, ValueError):
            stored = False
        if stored:
            got[k] = cache.get(k)
    return got


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_calibration_on_a_scheduler_and_two_workers_survives_a_killed_worker(tmp_path):
    (tmp_path / "study.toml").write_text(STUDY.format(root=ROOT))
    with open(tmp_path / "data.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["id", "material", "test", "quantity", "value", "uncertainty", "source"])
        w.writerow(["a", "hematite_friable", "cylinder_lift", "angle_of_repose_deg", "30", "2", "synthetic"])
    port = _free_port()
    address = "tcp://127.0.0.1:%d" % port
    env = dict(os.environ, OMP_NUM_THREADS="1")
    logs = [open(tmp_path / n, "w") for n in ("scheduler.log", "worker0.log", "worker1.log")]
    # docs/calibration.md, "A cluster": the scheduler, then one worker per command
    scheduler = _start([PYTHON, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port", str(port),
                        "--no-dashboard"], logs[0], env)
    workers = []
    out = tmp_path / "out"
    try:
        time.sleep(2.0)
        workers = [_start([PYTHON, "-m", "dask", "worker", address, "--nworkers", "1", "--nthreads", "1",
                           "--no-dashboard", "--local-directory", str(tmp_path / ("w%d" % k))], logs[k + 1], env)
                   for k in range(2)]
        cal = subprocess.Popen([PYTHON, "-m", "yadeext", "calibrate", str(tmp_path / "study.toml"), "--out", str(out),
                                "--scheduler", address], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True, cwd=ROOT)
        # kill worker 0 once the first run has finished (others in flight or queued)
        t0 = time.time()
        while not _finished_runs(out) and time.time() - t0 < 300 and cal.poll() is None:
            time.sleep(0.2)
        before = _finished_runs(out)
        assert before, "no run finished within 300 s: " + (cal.stdout.read() if cal.poll() is not None else "")
        assert cal.poll() is None, "the calibration finished before a worker could be killed"
        _stop(workers[0])
        text, _ = cal.communicate(timeout=600)
        assert cal.returncode == 0, text[-3000:]
        with open(out / "calibration.json") as f:
            res = json.load(f)
        after = _finished_runs(out)
        # nothing finished was lost or re-run: every earlier run is in the cache with the same result
        changed = {k: (v, after.get(k)) for k, v in before.items() if after.get(k) != v}
        assert not changed, changed
        # every run the calibration used is in the cache, none failed (the dead worker's run was re-run)
        assert res["runs_failed"] == 0 and len(after) == res["runs"] >= 4, (res["runs"], res["stop_reason"], len(after))
        assert res["best"]["theta"]["friction"] is not None
    finally:
        for p in workers + [scheduler]:
            _stop(p)
        for lg in logs:
            lg.close()
