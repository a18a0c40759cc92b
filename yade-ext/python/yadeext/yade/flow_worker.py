"""YADE side of a continuous-flow run (an equipment scene); started by yade_runner.run_yade_flow as::

    PYTHONPATH=<YADE's module path>:<yade-ext/python> /usr/bin/python3 -m yadeext.yade.flow_worker \
        input.json output.json [--threads N] [--quiet]

input.json: {"scene": a resolved scene (yade_runner.yade_scene) whose spheres are inserted later,
"flow": {...}} with

* ``schedule``: every sphere to insert (t_s, centers, radii, materials, velocities). Each is added
  (utils.sphere, mass and inertia from the density) after the chunk that ends at or after its time,
  so both engines insert the same spheres at the same step when the schedule is on chunk times
  (the caller's schedule is). Replaying a schedule, not YADE's sphere factories, is the choice: a
  factory (CircularFactory/BoxFactory) draws its own sizes and positions, so the two engines would
  see different feeds and their difference would mix feed noise with engine differences;
* ``belts``: walls whose surface moves along itself (a conveyor belt). YADE 2023.02a has no
  surface velocity: the belt's facets get ``state.vel`` = the belt's velocity (the contact law takes
  the relative velocity at the contact point from the bodies' states, so friction drags what lies
  on them, as on a belt) and are put back at their place after every step (NewtonIntegrator moves a
  non-dynamic body with its velocity, blocked DOFs or not; checked: a sphere set at rest on a 1 m/s
  facet belt, mu 0.5, reaches 2V/7 = 0.2857 m/s, measured 0.2861);
* ``rotations``: walls turning about an axis at an imposed speed (a RotationEngine on their facets,
  rotateAroundZero; YADE has no torque-limited drive);
* ``surface_rotations``: still walls whose surface turns about an axis (a body of revolution: a head
  pulley; the native engine's Scene.set_surface_rotation): each facet gets the surface's velocity at
  its own position, ``state.vel`` = omega x (pos - centre), and is put back after every step as a
  belt's facets are (a facet's whole area then moves at its centre's velocity; the native engine
  takes omega x (p - centre) at the contact point itself: on a 240-panel pulley the two differ by at
  most omega x half a panel, V pi / 240);
* ``sinks``: boxes; after every chunk every sphere whose centre is inside is erased and recorded
  (time, mass, diameter, material);
* ``torques``: walls whose torque about an axis is recorded ({"wall", "center", "axis"}): every
  ``torque_every_steps`` steps (default 1) the sum over the wall's facets of (pos - centre) x F + T
  (O.forces after the step: the forces of that step), dotted with the unit axis; each chunk's sample
  carries the mean of that chunk's readings (``torque_N_m``: wall -> value) and the output the number
  of readings. The native side samples Scene.wall_torque at the same steps (an imposed-speed shaft);
* ``contact_diagnostic`` (optional; issue 16 item 4): {"every", "t0_s", "shafts": [{"wall", "center",
  "disc_radius", "hub_radius", "disc_y", "thickness"}], "spike_N_m", "max_dumps"}: every ``every`` steps
  from t0_s each shaft's facet contacts split as ShaftBins does (output
  ``contact_diagnostic``), and the contact list of a reading whose |torque| exceeds spike_N_m;
* ``snapshot_steps`` (optional): at these iterations the spheres' state (centres, radii, materials,
  velocities, angular velocities) is recorded (output ``snapshots``); the schedule may carry
  ``angular_velocities`` (a snapshot replayed);
* ``region_counts`` (optional): {"boxes": [[lo, hi], ...], "diameter_edges": [...]}: each chunk's sample
  carries ``region_counts``, per box the number of spheres with the centre inside per diameter class;
* ``chunk_steps``, ``duration_s``; ``hold_up_x_range``: the hold-up is the mass with x inside it.

The output also has the final state of the spheres left (positions, leapfrog mid-step velocities,
angular velocities), in insertion order.

Per chunk (the native run_flow's order): the engine chunk, the sinks, the insertions, a sample
(t_s, mass fed, removed per sink, hold-up, mass in the system, particles). The largest overlap a
new sphere has with one already there is recorded (a schedule made for free flight can meet a
sphere that bounced; the caller reports it). Imports only the standard library, numpy (YADE's
own dependency), yadeext.util, yadeext.yade.worker and YADE.
"""
import argparse
import json
import math
import os
import sys
import time

from yadeext.util import ProgressLine, write_json_atomic
from yadeext.yade.worker import build_scene

__all__ = ["run", "main"]


def run(spec, threads=1, quiet=False):
    import numpy as np
    from yade import O, RotationEngine, Vector3, utils
    scene = dict(spec["scene"])
    scene["spheres"] = {k: [] for k in ("centers", "radii", "materials", "velocities", "angular_velocities",
                                        "blocked_dofs")}
    _, wall_ids, _ = build_scene(scene)
    flow = spec["flow"]
    mat_id = {m.label: k for k, m in enumerate(O.materials)}
    density = {m.label: m.density for m in O.materials}
    belts = []
    for b in flow.get("belts", []):
        for fid in wall_ids[b["wall"]]:
            st = O.bodies[fid].state
            st.vel = Vector3(*b["velocity"])
            belts.append((st, Vector3(st.pos), st.ori))
    for r in flow.get("surface_rotations", []):
        w = Vector3(*r["axis"])
        w = w * (r["angular_speed_rad_s"] / w.norm())
        c = Vector3(*r["center"])
        for fid in wall_ids[r["wall"]]:
            st = O.bodies[fid].state
            st.vel = w.cross(st.pos - c)
            belts.append((st, Vector3(st.pos), st.ori))
    rot = [RotationEngine(ids=list(wall_ids[r["wall"]]), rotationAxis=Vector3(*r["axis"]), rotateAroundZero=True,
                          zeroPoint=Vector3(*r["center"]), angularVelocity=r["angular_speed_rad_s"])
           for r in flow.get("rotations", [])]
    if rot:  # before NewtonIntegrator, which moves the facets with the velocity the engine gives them
        O.engines = O.engines[:-1] + rot + O.engines[-1:]
    torques = []
    for r in flow.get("torques", []):
        a = Vector3(*r["axis"])
        torques.append((r["wall"], list(wall_ids[r["wall"]]), Vector3(*r["center"]), a / a.norm()))
    torque_every = int(flow.get("torque_every_steps", 1))
    if torque_every < 1:
        raise ValueError("flow.torque_every_steps must be >= 1, got %d" % torque_every)
    torque_sum = {w: 0.0 for w, _, _, _ in torques}
    torque_n = [0, 0]            # readings in this chunk, in the whole run

    def read_torques():
        for w, ids, c, a in torques:
            tot = 0.0
            for fid in ids:
                tot += ((O.bodies[fid].state.pos - c).cross(O.forces.f(fid)) + O.forces.t(fid)).dot(a)
            torque_sum[w] += tot
        torque_n[0] += 1
        torque_n[1] += 1

    diag = _contact_diagnostic(flow.get("contact_diagnostic"), wall_ids)

    sch = flow["schedule"]
    order = sorted(range(len(sch["t_s"])), key=lambda i: sch["t_s"][i])
    nxt = 0
    sinks = [{"name": s["name"], "lo": np.array(s["lo"]), "hi": np.array(s["hi"]), "t": [], "m": [], "d": [],
              "mat": []} for s in flow["sinks"]]
    spheres = []                 # body ids of the spheres in the scene
    info = {}                    # body id -> (mass, radius, material)
    fed = [0.0]
    max_overlap = [0.0]
    x_lo, x_hi = flow["hold_up_x_range"]
    dt = O.dt
    k_chunk = int(flow["chunk_steps"])
    n_chunks = int(round(flow["duration_s"] / (k_chunk * dt)))
    half = 0.5 * dt

    def positions():
        if not spheres:
            return np.zeros((0, 3))
        return np.array([tuple(O.bodies[i].state.pos) for i in spheres])

    def insert(t):
        nonlocal nxt
        new = []
        while nxt < len(order) and sch["t_s"][order[nxt]] <= t + half:
            new.append(order[nxt])
            nxt += 1
        if not new:
            return
        x_old = positions()
        r_old = np.array([info[i][1] for i in spheres]) if spheres else np.zeros(0)
        for q in new:
            c, r = np.array(sch["centers"][q]), float(sch["radii"][q])
            if len(x_old):
                gap = np.linalg.norm(x_old - c, axis=1) - r_old - r
                if gap.min() < 0:
                    max_overlap[0] = max(max_overlap[0], float(-gap.min() / r))
            name = sch["materials"][q]
            b = utils.sphere(tuple(c), r, material=mat_id[name])
            b.state.vel = Vector3(*sch["velocities"][q])
            if "angular_velocities" in sch:
                b.state.angVel = Vector3(*sch["angular_velocities"][q])
            bid = O.bodies.append(b)
            spheres.append(bid)
            m = density[name] * 4.0 / 3.0 * math.pi * r ** 3
            info[bid] = (m, r, name)
            fed[0] += m
            x_old = np.vstack([x_old, c[None, :]]) if len(x_old) else c[None, :]
            r_old = np.append(r_old, r)

    def apply_sinks(t):
        if not spheres:
            return
        x = positions()
        keep = np.ones(len(spheres), bool)
        for s in sinks:
            inside = np.flatnonzero(np.all((x >= s["lo"]) & (x <= s["hi"]), axis=1) & keep)
            for j in inside:
                bid = spheres[j]
                m, r, name = info.pop(bid)
                s["t"].append(float(t))
                s["m"].append(m)
                s["d"].append(2.0 * r)
                s["mat"].append(name)
                O.bodies.erase(bid)
            keep[inside] = False
        spheres[:] = [b for b, k in zip(spheres, keep) if k]

    def sample(t):
        x = positions()
        if not np.all(np.isfinite(x)):
            # YADE has no guard of its own: a blow-up would otherwise run on to the end
            raise RuntimeError("non-finite sphere position at iteration %d (t = %g s): the simulation blew up"
                               % (O.iter, O.time))
        m = np.array([info[i][0] for i in spheres]) if spheres else np.zeros(0)
        hold = float(m[(x[:, 0] > x_lo) & (x[:, 0] < x_hi)].sum()) if len(m) else 0.0
        out = {"t_s": float(t), "mass_fed_kg": fed[0], "removed_kg": {s["name"]: float(sum(s["m"])) for s in sinks},
               "hold_up_kg": hold, "mass_in_system_kg": float(m.sum()), "particles": len(spheres)}
        rc = flow.get("region_counts")
        if rc:
            dd = np.array([2.0 * info[i][1] for i in spheres]) if spheres else np.zeros(0)
            out["region_counts"] = [np.histogram(dd[np.all((x >= np.array(lo)) & (x <= np.array(hi)), axis=1)],
                                                 bins=rc["diameter_edges"])[0].tolist() if len(dd) else
                                    [0] * (len(rc["diameter_edges"]) - 1) for lo, hi in rc["boxes"]]
        if torques:
            k = torque_n[0]
            out["torque_N_m"] = {w: (torque_sum[w] / k if k else None) for w in torque_sum}
            out["torque_readings"] = k
            for w in torque_sum:
                torque_sum[w] = 0.0
            torque_n[0] = 0
        return out

    snap_steps = set(int(k) for k in flow.get("snapshot_steps", []))
    snapshots = []
    insert(O.time)
    series = []
    bar = None if quiet else ProgressLine(flow["duration_s"], label="yade flow", particles=1)
    psteps = 0.0
    t_wall0 = time.time()
    for _ in range(n_chunks):
        n = len(spheres)
        for _ in range(k_chunk):
            O.step()
            for st, p, q in belts:   # the belt stays in place; its velocity is its surface's
                st.pos = p
                st.ori = q
            if torques and O.iter % torque_every == 0:
                read_torques()
            if diag and O.iter % diag["every"] == 0 and O.time >= diag["t0_s"]:
                diag["read"]()
            if O.iter in snap_steps:
                snapshots.append({"iter": O.iter, "t_s": O.time, "centers": positions().tolist(),
                                  "radii": [info[i][1] for i in spheres], "materials": [info[i][2] for i in spheres],
                                  "velocities": [list(O.bodies[i].state.vel) for i in spheres],
                                  "angular_velocities": [list(O.bodies[i].state.angVel) for i in spheres]})
        psteps += n * k_chunk
        t = O.time
        apply_sinks(t)
        insert(t)
        series.append(sample(t))
        if bar:
            bar.particles = max(len(spheres), 1)
            bar.update(t, O.iter)
    wall = time.time() - t_wall0
    if bar:
        bar.update(flow["duration_s"], O.iter, force=True)
    import yade.config
    return {"engine": "yade", "yade_version": str(getattr(yade.config, "version", "?")), "threads": int(O.numThreads),
            "dt": float(dt), "steps": int(O.iter), "chunk_steps": k_chunk, "wall_time_s": wall,
            "particle_steps": psteps, "particle_steps_per_s": psteps / wall if wall > 0 else None,
            "seconds_per_step": wall / O.iter if O.iter else None, "inserted": nxt,
            "scheduled": len(order), "insertion_overlap_max_fraction": max_overlap[0], "series": series,
            "torque_readings": torque_n[1], "torque_every_steps": torque_every,
            "final": {"positions": positions().tolist(),
                      "velocities": [list(O.bodies[i].state.vel) for i in spheres],
                      "angular_velocities": [list(O.bodies[i].state.angVel) for i in spheres]},
            "sinks": {s["name"]: {"times_s": s["t"], "masses_kg": s["m"], "diameters_m": s["d"], "materials": s["mat"]}
                      for s in sinks},
            **({"contact_diagnostic": diag["result"]()} if diag else {}),
            **({"snapshots": snapshots} if snap_steps else {})}


CLASSES = ("hub", "rim", "face")
N_THETA = 12
OVERLAP_EDGES = (0.05, 0.10, 0.20)


class ShaftBins:
    """The contact diagnostic's running sums for one shaft (issue 16 item 4; every reading adds once): the
    resisting torque about +y through the centre, -((p - c) x F)_y per contact (p the contact point, F the force on
    the wall), split into its normal and tangential parts and binned by facet class ("hub" within 1 cm of the hub
    radius, "rim" within 1 cm of the disc radius inside a disc's thickness, else "face"), by the contact point's
    angle atan2(z, x) (12 bins of 30 deg from -180), by the overlap / r (OVERLAP_EDGES) and whether the sphere's
    centre is inside the shaft's solid. The native side uses the same class on Scene.contacts()."""

    def __init__(self, center, disc_radius, hub_radius, disc_y, thickness):
        import numpy as np
        self.c = np.asarray(center, float)
        self.R, self.rh = float(disc_radius), float(hub_radius)
        self.disc_y = np.asarray(disc_y, float)
        self.t = float(thickness)
        self.n = 0
        self.cls = np.zeros((len(CLASSES), N_THETA, 2))      # [class, theta bin, normal/tangential]
        self.inside = np.zeros(2)                            # torque from contacts of spheres centred inside
        self.n_inside = 0                                    # readings x contacts with the centre inside
        self.ovl = np.zeros(len(OVERLAP_EDGES) + 1)
        self.total = []                                      # per reading: the shaft's resisting torque
        self.contacts = np.zeros(len(CLASSES))               # contact counts per class (summed over readings)
        self.fn = np.zeros(len(CLASSES))                     # normal force sums per class

    def add(self, p, f, normal, x, r, overlap):
        """One reading: arrays p, f (force on the wall), normal (unit, any sign), x, r, overlap of the shaft's
        contacts. Returns the reading's resisting torque."""
        import numpy as np
        self.n += 1
        if not len(p):
            self.total.append(0.0)
            return 0.0
        p, f, nrm, x = (np.asarray(a, float).reshape(-1, 3) for a in (p, f, normal, x))
        r, overlap = np.asarray(r, float), np.asarray(overlap, float)
        d = p - self.c
        fn_vec = (f * nrm).sum(axis=1)[:, None] * nrm
        ft_vec = f - fn_vec

        def res(F):
            return -(d[:, 2] * F[:, 0] - d[:, 0] * F[:, 2])
        tn, tt = res(fn_vec), res(ft_vec)
        rho = np.hypot(d[:, 0], d[:, 2])
        dy = np.min(np.abs((p[:, 1][:, None]) - self.disc_y[None, :]), axis=1)
        k = np.where(np.abs(rho - self.rh) < 0.01, 0,
                     np.where((np.abs(rho - self.R) < 0.01) & (dy <= 0.5 * self.t + 1e-3), 1, 2))
        th = np.floor((np.arctan2(d[:, 2], d[:, 0]) + math.pi) / (2 * math.pi) * N_THETA).astype(int) % N_THETA
        np.add.at(self.cls, (k, th, 0), tn)
        np.add.at(self.cls, (k, th, 1), tt)
        np.add.at(self.contacts, k, 1)
        np.add.at(self.fn, k, np.sqrt((fn_vec * fn_vec).sum(axis=1)))
        xc = x - self.c
        xrho = np.hypot(xc[:, 0], xc[:, 2])
        xdy = np.min(np.abs(x[:, 1][:, None] - self.disc_y[None, :]), axis=1)
        ins = (xrho < self.rh * math.cos(math.pi / 24)) | ((xrho < self.R * math.cos(math.pi / 24))
                                                           & (xdy < 0.5 * self.t))
        self.inside += [tn[ins].sum(), tt[ins].sum()]
        self.n_inside += int(ins.sum())
        ob = np.searchsorted(OVERLAP_EDGES, overlap / r)
        np.add.at(self.ovl, ob, tn + tt)
        tot = float(tn.sum() + tt.sum())
        self.total.append(tot)
        return tot

    def result(self):
        """Means per reading (N m): by class x theta x (normal, tangential), inside, by overlap bin; the
        per-reading totals; contact counts and mean normal force per class per reading."""
        import numpy as np
        n = max(self.n, 1)
        return {"readings": self.n, "by_class_theta_nt": (self.cls / n).tolist(), "classes": list(CLASSES),
                "inside_nt": (self.inside / n).tolist(), "inside_contacts_per_reading": self.n_inside / n,
                "by_overlap": (self.ovl / n).tolist(), "overlap_edges": list(OVERLAP_EDGES),
                "contacts_per_reading": (self.contacts / n).tolist(),
                "normal_force_per_reading": (self.fn / n).tolist(),
                "total": self.total}


def _contact_diagnostic(spec, wall_ids):
    """The optional contact diagnostic (module docstring): None, or {"every", "t0_s", "read", "result"}."""
    if not spec:
        return None
    from yade import O
    owner = {}
    bins = []
    for k, s in enumerate(spec["shafts"]):
        for fid in wall_ids[s["wall"]]:
            owner[fid] = k
        bins.append(ShaftBins(s["center"], s["disc_radius"], s["hub_radius"], s["disc_y"], s["thickness"]))
    dumps = []
    spike = float(spec.get("spike_N_m", float("inf")))
    max_dumps = int(spec.get("max_dumps", 0))

    def read():
        rows = [[] for _ in bins]
        for i in O.interactions:
            if not i.isReal:
                continue
            if i.id1 in owner:
                fid, sid = i.id1, i.id2
            elif i.id2 in owner:
                fid, sid = i.id2, i.id1
            else:
                continue
            g, ph = i.geom, i.phys
            f = -(ph.normalForce + ph.shearForce) if i.id1 == fid else ph.normalForce + ph.shearForce
            b = O.bodies[sid]
            rows[owner[fid]].append((sid, fid, tuple(g.contactPoint), tuple(f), tuple(g.normal), tuple(b.state.pos),
                                     b.shape.radius, g.penetrationDepth))
        for k, rw in enumerate(rows):
            cols = list(zip(*rw)) if rw else [()] * 8
            tot = bins[k].add(cols[2], cols[3], cols[4], cols[5], cols[6], cols[7])
            if abs(tot) > spike and len(dumps) < max_dumps:
                dumps.append({"t_s": O.time, "iter": O.iter, "shaft": k, "torque_N_m": tot, "contacts": rw})

    def result():
        return {"every": spec["every"], "t0_s": spec["t0_s"], "shafts": [b.result() for b in bins], "dumps": dumps}
    return {"every": int(spec["every"]), "t0_s": float(spec["t0_s"]), "read": read, "result": result}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("spec")
    ap.add_argument("out")
    ap.add_argument("--threads", "-j", type=int, default=1)
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    os.environ["OMP_NUM_THREADS"] = str(a.threads)
    with open(a.spec) as f:
        spec = json.load(f)
    write_json_atomic(a.out, run(spec, a.threads, a.quiet), strict=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
