"""Staged runs ("fill, act, settle"): one backend-neutral protocol, executed on either engine.

A staged run is a scene description (scene_description.py) plus a list of stages that read
like a lab protocol::

    {"scene": desc,
     "wall_labels": ["base_plate", "cylinder", ...],     # optional, one per desc["walls"]
     "snapshot_every_s": 0.25,                           # optional: positions every 0.25 s
     "stages": [
        {"name": "fill", "kinetic_energy_below_J": 1e-3, "max_duration_s": 3.0,
         "check_every_s": 0.02},
        {"name": "lift", "duration_s": 8.0,
         "translations": [{"wall": 1, "velocity": [0, 0, 0.05]}]},
        {"name": "settle", "kinetic_energy_below_J": 1e-4, "max_duration_s": 4.0}]}

A stage either runs for a fixed ``duration_s`` or until the translational kinetic energy of the
spheres (only those with centre above ``kinetic_energy_z_min`` if the spec gives one, so spillage
on a catch floor does not hold the stage) falls below ``kinetic_energy_below_J``, checked every
``check_every_s`` (default max_duration/200, at least 50 steps), not before ``min_duration_s``
(default 0) and at most ``max_duration_s``.  Rotation is left out on purpose: Hertz-Mindlin has no
resistance to spin about a contact normal, so a sphere resting on the plate can spin for ever
(seen) without moving the heap.  The same definition (leapfrog mid-step velocities) is computed on
both engines.  A fixed stage whose single translation moves a wall up may carry
``clear_particles: {"wall_bottom_z_m", "clearance_m"}``: it then ends (and the wall stops) as soon
as the wall's bottom is clearance_m above the highest sphere top at the stage start, duration_s
being the upper bound (a cylinder or gate lifted just clear of the fill).
``translations`` move a wall rigidly at a constant velocity during the stage (only with
``duration_s``, so both engines move it by exactly velocity x duration); each wall moves in at
most one stage (the native engine holds one translation window per wall).

A kinetic-energy stage may carry ``release_layers: {"layers": [[ids], ...], "interval_s", "clearance_m"}``
(a layered fill): the listed spheres are held still (every DOF blocked, velocity zero) at the stage
start, the unlisted ones are free; every ``interval_s`` (a whole number of steps, the same on both
engines) the next layer is moved straight down until its lowest sphere bottom is ``clearance_m``
above the highest top of the spheres already free (never up) and let go.  The kinetic-energy
criterion is checked only after the last release.  Moving a layer down takes its potential energy
m g dz out of the scene by hand (the native energy books do not count it).  A stage may also set its
own ``max_overlap_fraction`` (the native guard during that stage only; the spec's value after it).

Engines: ``run_staged_native`` (our engine, in this process) and ``run_staged_yade`` (YADE in a
subprocess, see yade_staged.py: TranslationEngine on the wall's facets, removed and the facets
stopped at the end of the stage).  Both return the same dict::

    {"engine", "n_spheres", "dt", "radii", "stages": [{"name", "t_start_s", "t_end_s", "steps",
      "kinetic_energy_J", "converged"}], "snapshots": [{"time_s", "stage", "positions"}],
     "final": {"positions", "velocities", "angular_velocities"}, "wall_time_s",
     "particle_steps_per_s", ...}

``max_overlap_fraction`` (optional, (0, 0.5]) sets the native engine's overlap guard (it stops the
run when an overlap exceeds that fraction of the smaller radius; Scene default 0.05); YADE has no
such guard.

Snapshots are taken every ``snapshot_every_s`` of simulated time and at the end of each stage.

``validate_staged`` is the one check of a spec (its scene through scene_description.validate, unless
it is a validated Description already); it returns a StagedSpec, which the runners take as is.
"""

import copy
import math
import numbers
import sys
import time

import numpy as np

from yadeext.description import scene_description as sd
from yadeext.util import Checked, Fields, ProgressLine, release_chunks, release_shift_m

__all__ = ["validate_staged", "validated", "StagedSpec", "run_staged_native", "run_staged_yade",
           "wall_displacements", "total_planned_time_s", "stage_duration"]

_SPEC_KEYS = {"scene", "stages", "wall_labels", "snapshot_every_s", "max_overlap_fraction",
              "kinetic_energy_z_min"}
_STAGE_KEYS = {"name", "duration_s", "kinetic_energy_below_J", "max_duration_s", "check_every_s",
               "min_duration_s", "translations", "clear_particles", "release_layers", "max_overlap_fraction"}
_RELEASE_KEYS = {"layers", "interval_s", "clearance_m"}


_FIELDS = Fields("staged run")


def _err(field, msg):
    _FIELDS.fail(field, msg)


def _pos_num(x, field, allow_zero=False):
    return _FIELDS.number(field, x, 0.0, None, lo_open=not allow_zero)


class StagedSpec(Checked):
    """A validated, normalised staged spec: what validate_staged returns and the runners take as is
    (as long as it is not edited: util.Checked)."""


def validated(spec):
    """``spec`` itself if it is a StagedSpec as validated (not edited since), else validate_staged(spec)."""
    return spec if isinstance(spec, StagedSpec) and spec.intact() else validate_staged(spec)


def validate_staged(spec):
    """Check a staged-run spec; return a normalised deep copy (scene validated too), a StagedSpec."""
    if not isinstance(spec, dict):
        _err("<spec>", "must be a dict")
    unknown = set(spec) - _SPEC_KEYS
    if unknown:
        _err(sorted(unknown)[0], "unknown key (allowed: %s)" % sorted(_SPEC_KEYS))
    if "scene" not in spec or "stages" not in spec:
        _err("scene" if "scene" not in spec else "stages", "is required")
    out = StagedSpec(scene=sd.validated(spec["scene"]))
    nw = len(out["scene"]["walls"])
    labels = spec.get("wall_labels")
    if labels is None:
        labels = ["wall%d" % i for i in range(nw)]
    if len(labels) != nw or not all(isinstance(s, str) and s for s in labels):
        _err("wall_labels", "must be %d non-empty strings (one per wall), got %r" % (nw, labels))
    out["wall_labels"] = list(labels)
    kz = spec.get("kinetic_energy_z_min")
    out["kinetic_energy_z_min"] = None if kz is None else _FIELDS.number("kinetic_energy_z_min", kz)
    mo = spec.get("max_overlap_fraction")
    out["max_overlap_fraction"] = None if mo is None else _FIELDS.number("max_overlap_fraction", mo, 0.0, 0.5,
                                                                          lo_open=True)
    se = spec.get("snapshot_every_s")
    out["snapshot_every_s"] = None if se is None else _pos_num(se, "snapshot_every_s")
    stages = spec["stages"]
    if not isinstance(stages, list) or not stages:
        _err("stages", "must be a non-empty list")
    moved = {}
    norm = []
    for k, st in enumerate(stages):
        f = "stages[%d]" % k
        if not isinstance(st, dict):
            _err(f, "must be a dict")
        unknown = set(st) - _STAGE_KEYS
        if unknown:
            _err(f + "." + sorted(unknown)[0], "unknown key (allowed: %s)" % sorted(_STAGE_KEYS))
        name = st.get("name")
        if not isinstance(name, str) or not name:
            _err(f + ".name", "must be a non-empty string")
        s = {"name": name, "translations": []}
        has_d = st.get("duration_s") is not None
        has_ke = st.get("kinetic_energy_below_J") is not None
        if has_d == has_ke:
            _err(f, "give exactly one of duration_s or kinetic_energy_below_J (with max_duration_s)")
        if has_d:
            s["duration_s"] = _pos_num(st["duration_s"], f + ".duration_s")
            for key in ("max_duration_s", "check_every_s", "min_duration_s"):
                if st.get(key) is not None:
                    _err(f + "." + key, "only with kinetic_energy_below_J")
        else:
            s["kinetic_energy_below_J"] = _pos_num(st["kinetic_energy_below_J"],
                                                   f + ".kinetic_energy_below_J")
            if st.get("max_duration_s") is None:
                _err(f + ".max_duration_s", "is required with kinetic_energy_below_J")
            s["max_duration_s"] = _pos_num(st["max_duration_s"], f + ".max_duration_s")
            ce = st.get("check_every_s")
            s["check_every_s"] = None if ce is None else _pos_num(ce, f + ".check_every_s")
            md = st.get("min_duration_s")
            s["min_duration_s"] = 0.0 if md is None else _pos_num(md, f + ".min_duration_s", allow_zero=True)
            if s["min_duration_s"] > s["max_duration_s"]:
                _err(f + ".min_duration_s", "must not exceed max_duration_s (%g s), got %r"
                     % (s["max_duration_s"], md))
        for j, tr in enumerate(st.get("translations") or []):
            g = "%s.translations[%d]" % (f, j)
            if not has_d:
                _err(g, "wall translations need a fixed duration_s (so both engines move the wall "
                        "by exactly velocity x duration)")
            if not isinstance(tr, dict) or set(tr) != {"wall", "velocity"}:
                _err(g, "must be {'wall': index, 'velocity': [vx, vy, vz]}")
            w = tr["wall"]
            if isinstance(w, bool) or not isinstance(w, numbers.Integral) or not 0 <= w < nw:
                _err(g + ".wall", "must be a wall index in [0, %d), got %r" % (nw, w))
            v = [float(c) for c in np.asarray(tr["velocity"], dtype=float).reshape(3)]
            if not all(math.isfinite(c) for c in v):
                _err(g + ".velocity", "must be 3 finite numbers [m/s]")
            if int(w) in moved:
                _err(g + ".wall", "wall %d (%s) already moves in stage %r; each wall moves in at most "
                                  "one stage" % (w, out["wall_labels"][w], moved[int(w)]))
            moved[int(w)] = name
            s["translations"].append({"wall": int(w), "velocity": v})
        cp = st.get("clear_particles")
        if cp is not None:  # checked after the translations, which it relies on
            g = f + ".clear_particles"
            if not has_d or not isinstance(cp, dict) or set(cp) != {"wall_bottom_z_m", "clearance_m"}:
                _err(g, "needs duration_s (the upper bound) and exactly the keys wall_bottom_z_m, clearance_m")
            trs = s["translations"]
            if len(trs) != 1 or not trs[0]["velocity"][2] > 0:
                _err(g, "needs exactly one translation moving up (velocity z > 0)")
            s["clear_particles"] = {"wall_bottom_z_m": _FIELDS.number(g + ".wall_bottom_z_m", cp["wall_bottom_z_m"]),
                                    "clearance_m": _pos_num(cp["clearance_m"], g + ".clearance_m", allow_zero=True)}
        rl = st.get("release_layers")
        if rl is not None:
            s["release_layers"] = _release_layers(rl, f + ".release_layers", has_d,
                                                  len(out["scene"]["spheres"]["radii"]))
            need = len(s["release_layers"]["layers"]) * s["release_layers"]["interval_s"]
            if s["max_duration_s"] < need:
                _err(f + ".max_duration_s", "must hold the releases (%d layers x %g s = %g s), got %g"
                     % (len(s["release_layers"]["layers"]), s["release_layers"]["interval_s"], need,
                        s["max_duration_s"]))
        mof = st.get("max_overlap_fraction")
        if mof is not None:
            s["max_overlap_fraction"] = _FIELDS.number(f + ".max_overlap_fraction", mof, 0.0, 0.5, lo_open=True)
        norm.append(s)
    out["stages"] = norm
    return out


def _release_layers(rl, g, has_d, n):
    if has_d:
        _err(g, "only on a kinetic-energy stage (kinetic_energy_below_J): the releases come first, then the criterion")
    if not isinstance(rl, dict) or set(rl) != _RELEASE_KEYS:
        _err(g, "must have exactly the keys %s" % sorted(_RELEASE_KEYS))
    layers = rl["layers"]
    if not isinstance(layers, list) or not layers:
        _err(g + ".layers", "must be a non-empty list of lists of sphere indices")
    seen = set()
    norm = []
    for k, layer in enumerate(layers):
        ids = np.asarray(layer)
        if ids.ndim != 1 or ids.size == 0 or not np.issubdtype(ids.dtype, np.integer):
            _err("%s.layers[%d]" % (g, k), "must be a non-empty list of sphere indices")
        if ids.min() < 0 or ids.max() >= n:
            _err("%s.layers[%d]" % (g, k), "sphere indices must be in [0, %d)" % n)
        ids = [int(i) for i in ids]
        if len(set(ids)) != len(ids) or seen.intersection(ids):
            _err("%s.layers[%d]" % (g, k), "a sphere is listed twice (each sphere is released once)")
        seen.update(ids)
        norm.append(ids)
    return {"layers": norm, "interval_s": _pos_num(rl["interval_s"], g + ".interval_s"),
            "clearance_m": _pos_num(rl["clearance_m"], g + ".clearance_m", allow_zero=True)}


def stage_duration(stage, positions, radii, z_min=None):
    """A fixed stage's duration: duration_s, or, with clear_particles, the time the (upward) moving
    wall needs until its bottom is clearance_m above the highest sphere top (never above duration_s)."""
    d = stage["duration_s"]
    cp = stage.get("clear_particles")
    if cp is None:
        return d
    top = positions[:, 2] + radii
    if z_min is not None:
        top = top[positions[:, 2] > z_min]
    if top.size == 0:
        return d
    vz = stage["translations"][0]["velocity"][2]
    return min(d, max(0.0, float(top.max()) - cp["wall_bottom_z_m"] + cp["clearance_m"]) / vz)


def total_planned_time_s(spec):
    """Upper bound of the simulated time (durations + max durations)."""
    return sum(s.get("duration_s") or s["max_duration_s"] for s in spec["stages"])


def wall_displacements(spec, stages_log, time_s):
    """Rigid displacement [m] of every wall at simulated time `time_s`, from the stage log."""
    disp = np.zeros((len(spec["scene"]["walls"]), 3))
    for st, log in zip(spec["stages"], stages_log):
        for tr in st["translations"]:
            dt = min(max(time_s - log["t_start_s"], 0.0), log["t_end_s"] - log["t_start_s"])
            disp[tr["wall"]] += dt * np.asarray(tr["velocity"])
    return disp


# -------------------------------------------------------------------------------- native engine

def run_staged_native(spec, parity=None, damping_model=None, threads=1, progress=True,
                      label="yade-ext"):
    """Run a staged spec on the native engine (see the module docstring for the result)."""
    from yadeext.core import native_runner
    from yadeext._version import __version__
    spec = validated(spec)
    scene = native_runner.build_scene(spec["scene"], parity=parity, damping_model=damping_model, threads=threads)
    info = scene.native_runner_info
    scene.dt = spec["scene"]["dt"]
    if spec["max_overlap_fraction"] is not None:
        scene.max_overlap_fraction = spec["max_overlap_fraction"]
    guard = scene.max_overlap_fraction  # a stage's own guard holds during that stage only
    wall_ids = info["wall_ids"]
    n = scene.num_spheres
    snap_every = spec["snapshot_every_s"]
    snapshots = []
    next_snap = [0.0]

    def snap(stage_name, force=False):
        if force and snapshots and abs(snapshots[-1]["time_s"] - scene.time) < 0.5 * scene.dt:
            return  # the periodic snapshot of this very step is already there
        if force or (snap_every is not None and scene.time >= next_snap[0] - 0.5 * scene.dt):
            snapshots.append({"time_s": float(scene.time), "stage": stage_name,
                              "positions": np.array(scene.positions)})
            if snap_every is not None:
                while next_snap[0] <= scene.time + 0.5 * scene.dt:
                    next_snap[0] += snap_every

    masses = np.asarray(scene.masses)
    z_min = spec["kinetic_energy_z_min"]

    def kinetic():
        """Translational kinetic energy of the spheres above z_min (all if None)."""
        v = np.asarray(scene.velocities)
        e = 0.5 * masses * np.einsum("ij,ij->i", v, v)
        if z_min is not None:
            e = e[np.asarray(scene.positions)[:, 2] > z_min]
        return float(e.sum())

    total = total_planned_time_s(spec)
    bar = ProgressLine(total, label=label, particles=n) if progress else None
    done_planned = 0.0
    steps0 = scene.steps
    t_wall0 = time.perf_counter()
    log = []
    snap(spec["stages"][0]["name"], force=True)
    for st in spec["stages"]:
        t0 = float(scene.time)
        if bar:
            bar.label = "%s %s" % (label, st["name"])
        scene.max_overlap_fraction = st.get("max_overlap_fraction") or guard
        planned = st.get("duration_s") or st["max_duration_s"]
        converged = None
        if "duration_s" in st:
            duration = stage_duration(st, np.asarray(scene.positions), np.asarray(scene.radii), z_min)
            for tr in st["translations"]:
                scene.set_translation(wall_ids[tr["wall"]], tr["velocity"], t0, t0 + duration)
            t_end = t0 + duration
            chunk = snap_every or duration / 50.0
            while scene.time < t_end - 0.5 * scene.dt:
                scene.run(duration=min(chunk, t_end - scene.time))
                snap(st["name"])
                if bar:
                    bar.update(done_planned + scene.time - t0, scene.steps - steps0)
        else:
            check = st["check_every_s"] or max(50 * scene.dt, st["max_duration_s"] / 200.0)
            t_end = t0 + st["max_duration_s"]
            converged = False
            if "release_layers" in st:
                _release_native(scene, st["release_layers"], snap_every, lambda: (snap(st["name"]), bar and bar.update(
                    done_planned + scene.time - t0, scene.steps - steps0)))
            while scene.time < t_end - 0.5 * scene.dt:
                scene.run(duration=min(check, t_end - scene.time))
                snap(st["name"])
                if bar:
                    bar.update(done_planned + scene.time - t0, scene.steps - steps0)
                if (scene.time - t0 >= st["min_duration_s"] - 0.5 * scene.dt
                        and kinetic() < st["kinetic_energy_below_J"]):
                    converged = True
                    break
        done_planned += planned
        ke = kinetic()
        log.append({"name": st["name"], "t_start_s": t0, "t_end_s": float(scene.time),
                    "steps": int(round((scene.time - t0) / scene.dt)), "kinetic_energy_J": ke,
                    "converged": converged})
        snap(st["name"], force=True)
    wall = time.perf_counter() - t_wall0
    if bar:
        bar.update(done_planned, scene.steps - steps0, force=True)
    steps = scene.steps - steps0
    return {"engine": "yadeext", "version": __version__, "parity": parity,
            "damping_model": info["damping_model"], "threads": int(scene.threads),
            "n_spheres": n, "dt": float(scene.dt), "radii": np.array(scene.radii),
            "stages": log, "snapshots": snapshots,
            "final": {"positions": np.array(scene.positions),
                      "velocities": np.array(scene.velocities),
                      "angular_velocities": np.array(scene.angular_velocities)},
            "steps": int(steps), "wall_time_s": wall,
            "particle_steps_per_s": n * steps / wall if wall > 0 else 0.0}


def _release_native(scene, rl, snapshot_every_s, after_chunk):
    """A layered fill on the native engine (the module docstring; yade_staged.py does the same)."""
    held = sorted(i for layer in rl["layers"] for i in layer)
    v = np.array(scene.velocities)
    v[held] = 0.0
    scene.set_velocities(v)
    w = np.array(scene.angular_velocities)
    w[held] = 0.0
    scene.set_angular_velocities(w)
    scene.block_dofs(held, "xyzXYZ")
    free = np.ones(scene.num_spheres, dtype=bool)
    free[held] = False
    radii = np.asarray(scene.radii)
    chunks = release_chunks(rl["interval_s"], scene.dt, snapshot_every_s)
    for layer in rl["layers"]:
        for c in chunks:
            scene.run(steps=c)
            after_chunk()
        x = np.array(scene.positions)
        dz = release_shift_m((x[free, 2] + radii[free]).tolist(), (x[layer, 2] - radii[layer]).tolist(),
                             rl["clearance_m"])
        if dz != 0.0:
            x[layer, 2] += dz
            scene.set_positions(x)
        scene.block_dofs(layer, "")
        free[layer] = True


# -------------------------------------------------------------------------------- YADE

def run_staged_yade(spec, threads=1, progress=True, timeout=None, workdir=None):
    """Run a staged spec in YADE (yadeext.yade.yade_staged in a subprocess under Debian's python3);
    the same result as run_staged_native.

    YADE's progress lines are streamed to our stderr; physics YADE lacks raises
    UnsupportedPhysicsError before anything runs; a blow-up in YADE raises PhysicsError.
    """
    from yadeext.core.errors import PhysicsError
    from yadeext.yade import yade_runner
    spec = validated(spec)
    payload = dict(spec, scene=yade_runner.yade_scene(spec["scene"]))

    def forward(line):
        if progress and line.startswith("[yade"):
            sys.stderr.write(line)
            sys.stderr.flush()
    try:
        res = yade_runner.run_worker("yade_staged", payload, threads=threads, timeout=timeout, workdir=workdir,
                                     on_line=forward, args=() if progress else ("--quiet",))
    except yade_runner.WorkerError as e:
        for line in e.stderr_lines:
            if line.startswith("PhysicsError:"):  # yade_staged's report of a non-finite state
                raise PhysicsError("YADE: " + line.split(":", 1)[1].strip()) from None
        raise
    res["radii"] = np.asarray(res["radii"])
    for s in res["snapshots"]:
        s["positions"] = np.asarray(s["positions"])
    for k in list(res["final"]):
        res["final"][k] = np.asarray(res["final"][k])
    return res
