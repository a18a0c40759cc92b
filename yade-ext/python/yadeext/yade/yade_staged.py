"""YADE side of a staged run (yadeext.lab.staged); started by yade_runner.run_worker as::

    PYTHONPATH=<YADE's module path>:<yade-ext/python> /usr/bin/python3 -m yadeext.yade.yade_staged \
        input.json output.json [--threads N] [--quiet]

input.json is a validated staged spec whose "scene" is already resolved for YADE
(yade_runner.yade_scene); the scene is built by yadeext.yade.worker.build_scene (same materials,
MatchMakers, facets, laws as the parity runs). Nothing is checked here (the caller did).  A stage's wall translation is a TranslationEngine on the wall's facets,
placed before NewtonIntegrator (which moves the non-dynamic facets with their velocity); at
the end of the stage the engine is removed and the facets' velocities are set to zero.  The
kinetic energy is the translational sum(0.5 m v^2) over the spheres above kinetic_energy_z_min
(leapfrog mid-step velocities, as the native engine's check; staged.py says why not rotation).
Imports only the standard library, yadeext.util, yadeext.yade.worker and YADE: the compiled engine is
never loaded into YADE's process.
"""
import json
import math
import os
import sys
import time

from yadeext.util import ProgressLine, release_chunks, release_shift_m, write_json_atomic
from yadeext.yade.worker import build_scene


def _v(x):
    return [float(x[0]), float(x[1]), float(x[2])]


class _Blowup(RuntimeError):
    pass


def _kinetic_energy(bodies, ids, z_min=None):
    ke = 0.0
    for i in ids:
        s = bodies[i].state
        if z_min is not None and s.pos[2] <= z_min:
            continue
        # translational only, as the native executor (staged.py: spin about a contact normal is free)
        ke += 0.5 * s.mass * s.vel.squaredNorm()
    if not math.isfinite(ke):
        # YADE has no guard of its own: a NaN would otherwise run on to the stage's time limit
        raise _Blowup("non-finite kinetic energy at iteration %d (t = %g s): the simulation blew up"
                      % (_O().iter, _O().time))
    return ke


def _O():
    from yade import O
    return O


def run(spec, threads=1, quiet=False):
    from yade import O, TranslationEngine, Vector3
    sphere_ids, wall_ids, _ = build_scene(spec["scene"])
    dt = O.dt
    n = len(sphere_ids)
    bodies = O.bodies
    snap_every = spec.get("snapshot_every_s")
    z_min = spec.get("kinetic_energy_z_min")
    snapshots = []
    next_snap = [0.0]

    def positions():
        return [_v(bodies[i].state.pos) for i in sphere_ids]

    def snap(stage, force=False):
        if force and snapshots and abs(snapshots[-1]["time_s"] - O.time) < 0.5 * dt:
            return
        if force or (snap_every is not None and O.time >= next_snap[0] - 0.5 * dt):
            snapshots.append({"time_s": float(O.time), "stage": stage, "positions": positions()})
            if snap_every is not None:
                while next_snap[0] <= O.time + 0.5 * dt:
                    next_snap[0] += snap_every

    def advance(seconds):
        k = int(round(seconds / dt))
        # O.run(k, True) polls (~40 ms per call); O.step() is synchronous: use it for short chunks
        if k > 400:
            O.run(k, True)
        else:
            for _ in range(k):
                O.step()
        return k

    total = sum(s.get("duration_s") or s["max_duration_s"] for s in spec["stages"])
    bar = None if quiet else ProgressLine(total, label="yade", particles=n)
    done_planned = 0.0
    steps = 0
    log = []
    t_wall0 = time.time()
    snap(spec["stages"][0]["name"], force=True)
    for st in spec["stages"]:
        t0 = float(O.time)
        if bar:
            bar.label = "yade %s" % st["name"]
        planned = st.get("duration_s") or st["max_duration_s"]
        converged = None
        engines = []
        for tr in st["translations"]:
            v = tr["velocity"]
            speed = math.sqrt(sum(c * c for c in v))
            if speed == 0.0:
                continue
            te = TranslationEngine(ids=list(wall_ids[tr["wall"]]),
                                   translationAxis=Vector3(*[c / speed for c in v]), velocity=speed)
            engines.append((te, tr["wall"]))
        if engines:
            O.engines = O.engines[:-1] + [e for e, _ in engines] + O.engines[-1:]
        if st.get("duration_s") is not None:
            duration = st["duration_s"]
            cp = st.get("clear_particles")
            if cp is not None:  # same rule as staged.stage_duration
                tops = [bodies[i].state.pos[2] + bodies[i].shape.radius for i in sphere_ids
                        if z_min is None or bodies[i].state.pos[2] > z_min]
                if tops:
                    vz = st["translations"][0]["velocity"][2]
                    duration = min(duration, max(0.0, max(tops) - cp["wall_bottom_z_m"] + cp["clearance_m"]) / vz)
            t_end = t0 + duration
            chunk = snap_every or duration / 50.0
            while O.time < t_end - 0.5 * dt:
                steps += advance(min(chunk, t_end - O.time))
                _kinetic_energy(bodies, sphere_ids)  # raises on a blow-up (non-finite state)
                snap(st["name"])
                if bar:
                    bar.update(done_planned + O.time - t0, steps)
        else:
            check = st.get("check_every_s") or max(50 * dt, st["max_duration_s"] / 200.0)
            t_end = t0 + st["max_duration_s"]
            converged = False
            rl = st.get("release_layers")
            if rl is not None:  # a layered fill: the same rule as staged._release_native
                held = [i for layer in rl["layers"] for i in layer]
                for i in held:
                    s_ = bodies[sphere_ids[i]].state
                    s_.vel, s_.angVel = Vector3(0, 0, 0), Vector3(0, 0, 0)
                    s_.blockedDOFs = "xyzXYZ"
                free = [True] * n
                for i in held:
                    free[i] = False
                chunks = release_chunks(rl["interval_s"], dt, snap_every)  # the native engine's step counts
                for layer in rl["layers"]:
                    for c in chunks:
                        steps += advance(c * dt)
                        snap(st["name"])
                        if bar:
                            bar.update(done_planned + O.time - t0, steps)
                    tops = [bodies[sphere_ids[i]].state.pos[2] + bodies[sphere_ids[i]].shape.radius
                            for i in range(n) if free[i]]
                    bottoms = [bodies[sphere_ids[i]].state.pos[2] - bodies[sphere_ids[i]].shape.radius
                               for i in layer]
                    dz = release_shift_m(tops, bottoms, rl["clearance_m"])
                    for i in layer:
                        s_ = bodies[sphere_ids[i]].state
                        if dz != 0.0:
                            s_.pos = s_.pos + Vector3(0, 0, dz)
                        s_.blockedDOFs = ""
                        free[i] = True
            while O.time < t_end - 0.5 * dt:
                steps += advance(min(check, t_end - O.time))
                snap(st["name"])
                if bar:
                    bar.update(done_planned + O.time - t0, steps)
                if (O.time - t0 >= st.get("min_duration_s", 0.0) - 0.5 * dt
                        and _kinetic_energy(bodies, sphere_ids, z_min) < st["kinetic_energy_below_J"]):
                    converged = True
                    break
        if engines:
            keep = [e for e in O.engines if not any(e is te for te, _ in engines)]
            O.engines = keep
            for _, w in engines:
                for fid in wall_ids[w]:
                    bodies[fid].state.vel = Vector3(0, 0, 0)
        done_planned += planned
        log.append({"name": st["name"], "t_start_s": t0, "t_end_s": float(O.time),
                    "steps": int(round((O.time - t0) / dt)),
                    "kinetic_energy_J": _kinetic_energy(bodies, sphere_ids, z_min), "converged": converged})
        snap(st["name"], force=True)
    wall = time.time() - t_wall0
    if bar:
        bar.update(done_planned, steps, force=True)
    import yade.config
    final = {"positions": positions(),
             "velocities": [_v(bodies[i].state.vel) for i in sphere_ids],
             "angular_velocities": [_v(bodies[i].state.angVel) for i in sphere_ids]}
    return {"engine": "yade", "yade_version": str(getattr(yade.config, "version", "?")),
            "threads": int(O.numThreads), "n_spheres": n, "dt": float(dt),
            "radii": [float(bodies[i].shape.radius) for i in sphere_ids],
            "stages": log, "snapshots": snapshots, "final": final, "steps": steps,
            "wall_time_s": wall, "particle_steps_per_s": n * steps / wall if wall > 0 else 0.0}


def main(argv=None):
    import argparse
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("spec")
    ap.add_argument("out")
    ap.add_argument("--threads", "-j", type=int, default=1)
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    os.environ["OMP_NUM_THREADS"] = str(a.threads)
    with open(a.spec) as f:
        spec = json.load(f)
    try:
        res = run(spec, a.threads, a.quiet)
    except _Blowup as e:
        sys.stderr.write("PhysicsError: %s\n" % e)
        return 4
    write_json_atomic(a.out, res, strict=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())

