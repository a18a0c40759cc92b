"""yadeext.executor: run keys, the run cache, the worker function and the Executor (in-process and
on a two-worker LocalCluster).

Three distinct simulations in the whole file, all on a 251-sphere cylinder lift: the tiny run
(~4 s on one core), the same run with a 0.1 % overlap guard (a PhysicsError within a few hundred
steps) and the same run with an unknown rig field (a TestFileError before anything runs)."""
import copy
import io
import json
import os
import re
import shutil
import sys
import tomllib

import psutil
import pytest

import yadeext
from yadeext import executor, materials, repose, rigs
from yadeext.calibration.executor import Executor, RunCache, code_version, run_key, simulate

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
TEST_FILE = os.path.join(ROOT, "studies", "repose", "cylinder_lift_hematite_friable.toml")
# distributed 2022.12 on Python 3.11's tornado: "make_current is deprecated" when a cluster starts
pytestmark = pytest.mark.filterwarnings("ignore:make_current is deprecated:DeprecationWarning")
LINE_RE = re.compile(r"^\[(\w+)\] (\d+)/(\d+) done \((\d+) cached\), last [\d.]+ s, elapsed \d+ s, "
                     r"ETA (\d+ s|\d+ min \d+ s)")


def tiny():
    t = repose.load_test(TEST_FILE)
    t["rig"]["inner_diameter_dmax"] = 5.0
    t["rig"]["lift_speed_m_s"] = 0.2
    t["run"]["max_settle_s"] = 3.0
    t["run"]["max_fill_s"] = 3.0
    return t


def overlapping():
    t = tiny()
    t["run"]["max_overlap_fraction"] = 0.001      # the fill's impacts exceed it: PhysicsError
    return t


def invalid():
    t = tiny()
    t["rig"]["no_such_field"] = 1.0               # TestFileError in build_test
    return t


class Interrupting(io.StringIO):
    """A progress stream that raises KeyboardInterrupt at its n-th line (as Ctrl-C would)."""

    def __init__(self, at_line):
        super().__init__()
        self.at_line = at_line

    def write(self, s):
        super().write(s)
        if self.getvalue().count("\n") >= self.at_line:
            raise KeyboardInterrupt


# ------------------------------------------------------------------------------ code, keys

def test_code_version_covers_the_engine_and_the_modules_and_is_computed_once():
    v = code_version()
    assert set(v) == {"yadeext", "digest", "git"}
    assert v["yadeext"] == yadeext.__version__
    assert re.fullmatch(r"[0-9a-f]{64}", v["digest"])
    pkg = executor.PACKAGE_DIR
    # every hashed file exists (a missing one would be hashed as absent, silently)
    for name in ("_yadeext.so",) + tuple(m + ".py" for m in executor.CODE_MODULES):
        assert os.path.isfile(os.path.join(pkg, name)), name
    assert executor._CODE_VERSION is not None and code_version() == v


def test_run_key_is_stable_and_ignores_path_threads_and_snapshots():
    t = tiny()
    k = run_key(t)
    assert re.fullmatch(r"[0-9a-f]{64}", k)
    assert run_key(copy.deepcopy(t)) == k
    u = copy.deepcopy(t)
    u["_path"] = "/elsewhere/other_name.toml"
    u["run"]["threads"] = 7
    u["run"]["snapshot_every_s"] = 0.1
    assert run_key(u) == k
    # the bare file contents (no defaults, no _path) key like the checked dict
    with open(TEST_FILE, "rb") as f:
        raw = tomllib.load(f)
    assert run_key(raw) == run_key(repose.load_test(TEST_FILE))
    assert run_key(raw) != k


@pytest.mark.parametrize("edit", [
    lambda t: t["interaction"]["particle_particle"].__setitem__("friction_static", 0.7),
    lambda t: t["interaction"]["particle_wall"].__setitem__("rolling_damping", 0.31),
    lambda t: t["particles"].__setitem__("seed", 2),
    lambda t: t["rig"].__setitem__("lift_speed_m_s", 0.2000001),
    lambda t: t["run"].__setitem__("max_settle_s", 3.5),
    lambda t: t["materials"].__setitem__("dynamic_column_as", "dynamic_friction"),
])
def test_run_key_changes_with_any_physics_number(edit):
    t = tiny()
    u = copy.deepcopy(t)
    edit(u)
    assert run_key(u) != run_key(t)


def _edit_file(path, old, new):
    with open(path) as f:
        text = f.read()
    assert old in text, (path, old)
    with open(path, "w") as f:
        f.write(text.replace(old, new, 1))


def test_run_key_follows_the_card_and_geometry_files_not_their_place(tmp_path, monkeypatch):
    t = tiny()
    k = run_key(t)
    mats = tmp_path / "materials"
    geom = tmp_path / "geometry"
    shutil.copytree(materials.MATERIALS_DIR, mats)
    shutil.copytree(rigs.GEOMETRY_DIR, geom)
    monkeypatch.setattr(materials, "MATERIALS_DIR", mats)
    monkeypatch.setattr(rigs, "GEOMETRY_DIR", str(geom))
    monkeypatch.setattr(rigs.base, "GEOMETRY_DIR", str(geom))  # the rig table reads it from its base module
    assert run_key(t) == k                        # same bytes elsewhere: same key
    keys = {k}
    # a particle card, the particle-wall pair card, the rig's parameter file, a wall card
    for path in (mats / "hematite_friable.toml", mats / "pairs" / "hematite_friable__steel.toml",
                 geom / "cylinder_lift.toml", mats / "steel.toml"):
        with open(path, "a") as f:
            f.write("\n# edited\n")
        keys.add(run_key(t))
    assert len(keys) == 5
    last = run_key(t)
    # a card removed from MATERIALS_DIR is found among the built-in cards (searched after it): the
    # same bytes give the same key
    os.remove(mats / "pairs" / "hematite_friable__hematite_friable.toml")
    assert run_key(t) == last
    # a card found nowhere still gives a key (the run will fail and is cached as failed)
    u = copy.deepcopy(t)
    u["materials"]["particle"] = "no_such_ore"
    assert run_key(u) not in keys


def test_run_key_follows_the_code_digest():
    t = tiny()
    other = dict(code_version(), digest="0" * 64)
    assert run_key(t, code=other) != run_key(t)
    assert run_key(t, code="0" * 64) == run_key(t, code=other)
    assert run_key(t, code=code_version()) == run_key(t)


# ------------------------------------------------------------------------------ cache

def test_cache_round_trip_and_partial_files(tmp_path):
    cache = RunCache(tmp_path)
    t = tiny()
    key = run_key(t)
    assert cache.get(key) is None and cache.keys() == []
    summary = {"test": "x", "status": "ok", "angle_of_repose_deg": 33.25, "angle_spread_deg": 1.5,
               "angles": {"central_flank": {"mean_deg": 33.25, "sd_deg": None, "se_deg": None, "n": 1}},
               "bulk_density_kg_m3": 2100.0, "particle_count": 251, "settled": True,
               "wall_time_s": 4.0, "simulated_time_s": 2.0, "error": None, "error_kind": None,
               "code_digest": code_version()["digest"], "cached": False, "tag": "dropped"}
    cache.put(key, t, summary)
    d = cache.run_dir(key)
    assert d == os.path.join(str(tmp_path), "runs", key[:2], key)
    got = cache.get(key)
    want = {k: v for k, v in summary.items() if k not in ("cached", "tag")}
    assert got == dict(want, run_key=key)
    with open(os.path.join(d, "test.json")) as f:
        assert json.load(f) == json.loads(json.dumps(t))
    assert cache.keys() == [key]
    assert sorted(os.listdir(d)) == ["result.json", "test.json"]     # no temporary files left
    path = os.path.join(d, "result.json")
    with open(path) as f:
        text = f.read()
    for broken in (text[: len(text) // 2], "", "[1, 2]", json.dumps({"status": "running"}),
                   json.dumps(dict(want, run_key="f" * 64))):
        with open(path, "w") as f:
            f.write(broken)
        assert cache.get(key) is None, broken[:40]
    os.remove(path)
    assert cache.get(key) is None and cache.keys() == []


def test_simulate_records_an_invalid_test_as_failed(tmp_path):
    s = simulate(invalid(), tmp_path / "run")
    assert set(s) == set(executor.SUMMARY_KEYS)
    assert s["status"] == "failed" and s["error_kind"] == "invalid"
    assert s["error"].startswith("TestFileError:") and "no_such_field" in s["error"]
    assert s["angle_of_repose_deg"] is None
    with open(tmp_path / "run" / "result.json") as f:
        assert json.load(f)["status"] == "failed"
    # a worker with other code refuses the run, and leaves nothing that reads as a result
    s = simulate(tiny(), tmp_path / "other", code_digest="0" * 64)
    assert s["status"] == "failed" and s["error_kind"] == "transient" and "CodeMismatch" in s["error"]
    assert not os.path.exists(tmp_path / "other" / "result.json")


# ------------------------------------------------------------------------------ Executor, in-process

@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    """One serial session over tiny (twice: other _path and threads), overlapping and invalid."""
    cache_dir = tmp_path_factory.mktemp("cache")
    dup = tiny()
    dup["_path"] = "/somewhere/else.toml"
    dup["run"]["threads"] = 2
    tests = [tiny(), overlapping(), dup, invalid()]
    stream = io.StringIO()
    with Executor(cache_dir, scheduler="serial", label="t", stream=stream) as ex:
        results = ex.run(tests, tags=["a", "b", "c", "d"])
    return {"dir": cache_dir, "tests": tests, "results": results, "log": stream.getvalue()}


def test_serial_runs_each_key_once_and_records_failures(serial):
    ok, over, dup, bad = serial["results"]
    assert [r["tag"] for r in serial["results"]] == ["a", "b", "c", "d"]
    assert all(r["cached"] is False for r in serial["results"])
    assert ok["status"] == "ok" and 0.0 < ok["angle_of_repose_deg"] < 90.0
    assert ok["particle_count"] == 251 and ok["settled"] is True and ok["error"] is None
    assert ok["simulated_time_s"] > 0 and ok["bulk_density_kg_m3"] > 0
    assert dup["run_key"] == ok["run_key"]
    assert {k: v for k, v in dup.items() if k != "tag"} == {k: v for k, v in ok.items() if k != "tag"}
    assert over["status"] == "failed" and over["error_kind"] == "physics"
    assert over["error"].startswith("PhysicsError:") and "overlap" in over["error"]
    assert over["angle_of_repose_deg"] is None and over["particle_count"] == 251
    assert bad["status"] == "failed" and bad["error_kind"] == "invalid"
    # one progress line per run (3 runs for 4 tests), after the start line
    lines = serial["log"].splitlines()
    assert lines[0] == "[t] 4 tests, 3 runs: 0 cached, 3 to run in this process"
    assert [LINE_RE.match(l).group(2, 3, 4) for l in lines[1:]] == [("1", "3", "0"), ("2", "3", "0"),
                                                                    ("3", "3", "0")]
    assert "PhysicsError" in lines[2] and "TestFileError" in lines[3]
    # the whole result lies in the run dir; the test that ran beside it
    cache = RunCache(serial["dir"])
    with open(os.path.join(cache.run_dir(ok["run_key"]), "result.json")) as f:
        full = json.load(f)
    assert full["angle_of_repose_deg"] == ok["angle_of_repose_deg"] and "stages" in full
    assert full["run_key"] == ok["run_key"]
    with open(os.path.join(cache.run_dir(ok["run_key"]), "test.json")) as f:
        assert json.load(f)["_path"] == serial["tests"][0]["_path"]
    assert sorted(cache.keys()) == sorted({r["run_key"] for r in serial["results"]})


def test_second_session_takes_everything_from_the_cache(serial):
    cache = RunCache(serial["dir"])
    paths = [os.path.join(cache.run_dir(r["run_key"]), "result.json") for r in serial["results"]]
    mtimes = [os.stat(p).st_mtime_ns for p in paths]
    stream = io.StringIO()
    with Executor(serial["dir"], scheduler="serial", label="t", stream=stream) as ex:
        again = ex.run(serial["tests"])
    assert all(r["cached"] is True for r in again)
    for a, b in zip(again, serial["results"]):
        assert {k: v for k, v in a.items() if k not in ("cached", "tag")} == \
               {k: v for k, v in b.items() if k not in ("cached", "tag")}
    assert [os.stat(p).st_mtime_ns for p in paths] == mtimes          # nothing ran, nothing written
    assert stream.getvalue().splitlines() == ["[t] 4 tests, 3 runs: 3 cached, 0 to run in this process"]


def test_retry_failed_runs_only_the_failures_again(serial, tmp_path):
    shutil.copytree(serial["dir"], tmp_path / "c")
    with Executor(tmp_path / "c", scheduler="serial", retry_failed=True, progress=False) as ex:
        again = ex.run(serial["tests"])
    assert [r["cached"] for r in again] == [True, False, True, False]
    assert [r["status"] for r in again] == ["ok", "failed", "ok", "failed"]


def test_a_killed_driver_resumes_from_the_cache(tmp_path):
    tests = [invalid(), overlapping()]
    # Ctrl-C right after the first run's progress line (line 1 is the start line)
    with pytest.raises(KeyboardInterrupt):
        with Executor(tmp_path, scheduler="serial", stream=Interrupting(2)) as ex:
            ex.run(tests)
    cache = RunCache(tmp_path)
    k0, k1 = run_key(tests[0]), run_key(tests[1])
    assert cache.keys() == [k0] and cache.get(k1) is None
    stream = io.StringIO()
    with Executor(tmp_path, scheduler="serial", stream=stream) as ex:
        res = ex.run(tests)
    assert [r["cached"] for r in res] == [True, False]
    assert res[1]["error_kind"] == "physics"
    assert stream.getvalue().startswith("[runs] 2 tests, 2 runs: 1 cached, 1 to run")


# ------------------------------------------------------------------------------ Executor, Dask

def test_local_cluster_runs_match_serial_and_ctrl_c_stops_the_workers(serial, tmp_path):
    before = {p.pid for p in psutil.Process().children(recursive=True)}
    stream = io.StringIO()
    ex = Executor(tmp_path, n_workers=2, label="dask", stream=stream)
    try:
        assert ex.n_workers == 2
        # the workers import this yadeext from this interpreter, with one OpenMP thread each
        info = ex.client.run(lambda: (sys.executable, yadeext.__file__,
                                      os.environ.get("OMP_NUM_THREADS")))
        assert len(info) == 2
        assert set(info.values()) == {(sys.executable, yadeext.__file__, "1")}
        res = ex.run([tiny(), overlapping()])
        # the same key gives the same numbers in a worker process as in this one
        assert res[0]["run_key"] == serial["results"][0]["run_key"]
        for k in ("status", "angle_of_repose_deg", "bulk_density_kg_m3", "simulated_time_s"):
            assert res[0][k] == serial["results"][0][k], k
        assert res[1]["status"] == "failed" and res[1]["error_kind"] == "physics"
        assert [r["cached"] for r in res] == [False, False]
        assert RunCache(tmp_path).get(res[0]["run_key"])["angle_of_repose_deg"] == \
            res[0]["angle_of_repose_deg"]
        lines = stream.getvalue().splitlines()
        assert lines[0] == "[dask] 2 tests, 2 runs: 0 cached, 2 to run on 2 workers"
        assert [LINE_RE.match(l).group(2) for l in lines[1:]] == ["1", "2"]
        # the worker processes (not multiprocessing's resource tracker, which lives as long as
        # this interpreter)
        workers = [p for p in psutil.Process().children(recursive=True)
                   if p.pid not in before and "spawn_main" in " ".join(p.cmdline())]
        assert len(workers) == 2
        # Ctrl-C while a run is in flight: the cluster closes, its processes end, nothing is cached
        third = tiny()
        third["particles"]["seed"] = 2
        # long enough (a wider tube, a long settle) to be surely in flight when the cluster closes: a tiny
        # run could finish, and be cached (rightly: atomically, whole), during the shutdown
        third["rig"]["inner_diameter_dmax"] = 10.0
        third["run"]["max_settle_s"] = 30.0
        ex.stream = Interrupting(1)
        with pytest.raises(KeyboardInterrupt):
            ex.run([third])
        assert ex.client is None and ex.cluster is None
        gone, alive = psutil.wait_procs(workers, timeout=20)
        assert alive == []
        assert RunCache(tmp_path).get(run_key(third)) is None
        with pytest.raises(RuntimeError, match="closed"):
            ex.run([third])
    finally:
        ex.close()
