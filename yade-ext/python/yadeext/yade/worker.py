"""The YADE side of a run: builds and runs a resolved YADE scene inside YADE's interpreter.

Started by yadeext.yade.yade_runner.run_yade (never by hand) as::

    PYTHONPATH=<YADE's module path>:<yade-ext/python> /usr/bin/python3 -m yadeext.yade.worker \
        scene.json out.json [--threads N]

scene.json is what yade_runner.yade_scene(desc) resolved from a validated scene description: the
materials with their FrictMat friction angle, the per-pair restitution and friction angle (the
MatchMakers), the spheres, every wall as its facets, DMT's gamma and the moment law's (krot, eta).
Nothing is decided or checked here: the caller validated the description and checked that YADE can
run it. This module imports only the standard library, yadeext.util and YADE (absolute ``yade``,
YADE's own module); the compiled engine is loaded into YADE's process only by the adhesion
extension (yadeext.yade.adhesion_extension), when the scene asks for it.

The output (out.json) and its conventions: see yade_runner's module docstring and CONVENTIONS.
"""
import argparse
import os
import sys
import time

from yadeext.util import write_json_atomic

__all__ = ["CONVENTIONS", "build_scene", "record_frame", "run_in_yade", "main"]

CONVENTIONS = {
    "normal": "unit vector from body1 towards body2 (for sphere-facet body1 is the facet)",
    "normal_force": "phys.normalForce: normal force on body2 incl. viscous damping "
                    "(body1 gets the opposite); clipped to >= 0 along the normal without "
                    "adhesion; with DMT elastic = kno uN^1.5 - adhesionForce (may be "
                    "tensile), viscous part capped at adhesionForce under net tension",
    "shear_force": "phys.shearForce: tangential force on body2 (body1 gets the opposite)",
    "overlap": "geom.penetrationDepth (> 0 in contact)",
    "rolling_moment": "phys.momentBend + phys.momentTwist: the contact moment on body2 "
                      "(body1 gets the opposite); zero without includeMoment",
    "positions": "x(t), t = step*dt",
    "velocities": "leapfrog mid-step velocity v(t - dt/2)",
    "angular_velocities": "leapfrog mid-step angular velocity w(t - dt/2)",
    "contact_forces_time": "computed from the positions of the previous frame, "
                           "i.e. at t - dt; frame 0 has no contacts",
}


def build_scene(scene):
    """Build a resolved scene (yade_runner.yade_scene) in O. Returns (sphere ids, wall facet ids per
    wall, body map {body id: {"sphere": i} or {"wall": w, "facet": f}})."""
    from yade import O, utils, MatchMaker, FrictMat, ForceResetter, InsertionSortCollider, \
        Bo1_Sphere_Aabb, Bo1_Facet_Aabb, InteractionLoop, Ig2_Sphere_Sphere_ScGeom, \
        Ig2_Facet_Sphere_ScGeom, Ip2_FrictMat_FrictMat_MindlinPhys, \
        Law2_ScGeom_MindlinPhys_Mindlin, NewtonIntegrator, Vector3

    O.reset()
    mat_id = {}
    for m in scene["materials"]:
        mat_id[m["name"]] = O.materials.append(FrictMat(
            young=m["young_modulus"], poisson=m["poisson_ratio"], density=m["density"],
            frictionAngle=m["friction_angle"], label=m["name"]))
    en_m, fa_m = [], []
    for p in scene["pairs"]:
        a, b = (mat_id[x] for x in p["materials"])
        en_m.append((a, b, p["restitution"]))
        fa_m.append((a, b, p["friction_angle"]))

    sp = scene["spheres"]
    sphere_ids = []
    for c, r, mn, v, w, bd in zip(sp["centers"], sp["radii"], sp["materials"], sp["velocities"],
                                  sp["angular_velocities"], sp["blocked_dofs"]):
        b = utils.sphere(tuple(c), r, material=mat_id[mn])
        if set(bd) == set("xyzXYZ"):
            b.dynamic = False
        b.state.blockedDOFs = bd
        b.state.vel = Vector3(*v)
        b.state.angVel = Vector3(*w)
        sphere_ids.append(O.bodies.append(b))

    wall_ids = []
    for w in scene["walls"]:
        ids = [O.bodies.append(utils.facet([tuple(c) for c in t], material=mat_id[w["material"]], fixed=True))
               for t in w["facets"]]
        wall_ids.append(ids)

    ip2_kw, law_kw = {}, {}
    if scene["gamma"] > 0.0:  # DMT: adhesionForce = 4 pi R* gamma
        ip2_kw["gamma"] = scene["gamma"]
        law_kw["includeAdhesion"] = True
    rolling = scene["rolling"]
    if rolling is not None:  # YADE's moment law (ktwist stays 0)
        ip2_kw["krot"] = rolling["krot"]
        ip2_kw["eta"] = rolling["eta"]
        law_kw["includeMoment"] = True
    O.engines = [
        ForceResetter(),
        InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Facet_Aabb()]),
        InteractionLoop(
            [Ig2_Sphere_Sphere_ScGeom(), Ig2_Facet_Sphere_ScGeom(hertzian=True)],
            [Ip2_FrictMat_FrictMat_MindlinPhys(en=MatchMaker(matches=en_m),
                                               es=MatchMaker(matches=en_m),
                                               frictAngle=MatchMaker(matches=fa_m),
                                               **ip2_kw)],
            [Law2_ScGeom_MindlinPhys_Mindlin(**law_kw)]),
        NewtonIntegrator(damping=0.0, gravity=Vector3(*scene["gravity"])),
    ]
    O.dt = scene["dt"]
    body_map = {}
    for i, bid in enumerate(sphere_ids):
        body_map[bid] = {"sphere": i}
    for wi, ids in enumerate(wall_ids):
        for fi, bid in enumerate(ids):
            body_map[bid] = {"wall": wi, "facet": fi}
    return sphere_ids, wall_ids, body_map


def _v(x):
    return [float(x[0]), float(x[1]), float(x[2])]


def record_frame(sphere_ids, body_map):
    from yade import O
    bodies = O.bodies
    pos, vel, avel = [], [], []
    for bid in sphere_ids:
        s = bodies[bid].state
        pos.append(_v(s.pos))
        vel.append(_v(s.vel))
        avel.append(_v(s.angVel))
    contacts = []
    for I in O.interactions:
        if not I.isReal:
            continue
        g, ph = I.geom, I.phys
        contacts.append({
            "id1": I.id1, "id2": I.id2,
            "body1": body_map.get(I.id1), "body2": body_map.get(I.id2),
            "normal_force": _v(ph.normalForce), "shear_force": _v(ph.shearForce),
            "overlap": float(g.penetrationDepth), "normal": _v(g.normal),
            "contact_point": _v(g.contactPoint), "is_sliding": bool(ph.isSliding),
            "adhesion_force": float(ph.adhesionForce),
            "rolling_moment": _v(ph.momentBend + ph.momentTwist),
            "max_bend_pl": float(ph.maxBendPl),
        })
    contacts.sort(key=lambda c: (c["id1"], c["id2"]))
    return {"step": int(O.iter), "time": float(O.time), "positions": pos,
            "velocities": vel, "angular_velocities": avel, "contacts": contacts}


def run_in_yade(scene, threads=1):
    """Build and run a resolved scene inside the current (YADE-enabled) interpreter; the output dict."""
    from yade import O
    import yade.config
    sphere_ids, wall_ids, body_map = build_scene(scene)
    ext = None
    if scene.get("adhesion_extension"):
        from yadeext.yade.adhesion_extension import install
        ext = install(scene, sphere_ids)

    def frame():
        fr = record_frame(sphere_ids, body_map)
        if ext is not None and ext.record_forces:
            # the force the extension added to each sphere in the step that led to this frame
            fr["adhesion_extension_force"] = ext.last_force.tolist()
        return fr
    steps, every = scene["run"]["steps"], scene["run"]["record_every"]
    frames = [frame()]
    t0 = time.time()
    done = 0
    while done < steps:
        k = min(every, steps - done)
        for _ in range(k):  # O.step() is synchronous; O.run(k, True) polls (~40 ms/call)
            O.step()
        done += k
        frames.append(frame())
    wall = time.time() - t0
    return {"engine": "yade", "yade_version": str(getattr(yade.config, "version", "?")),
            "threads": int(O.numThreads), "threads_requested": int(threads),
            "dt": scene["dt"], "steps": steps, "record_every": every,
            "n_spheres": len(sphere_ids), "sphere_body_ids": sphere_ids,
            "wall_facet_body_ids": wall_ids, "wall_time_s": wall,
            "adhesion": {"gamma": float(O.engines[2].physDispatcher.functors[0].gamma),
                         "includeAdhesion": bool(O.engines[2].lawDispatcher.functors[0]
                                                 .includeAdhesion)},
            "rolling": {"includeMoment": bool(O.engines[2].lawDispatcher.functors[0]
                                              .includeMoment),
                        "krot": float(O.engines[2].physDispatcher.functors[0].krot),
                        "ktwist": float(O.engines[2].physDispatcher.functors[0].ktwist),
                        "eta": float(O.engines[2].physDispatcher.functors[0].eta)},
            "adhesion_extension": ext.summary() if ext is not None else None,
            "conventions": CONVENTIONS, "frames": frames}


def main(argv=None):
    import json
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scene")
    ap.add_argument("out")
    ap.add_argument("--threads", "-j", type=int, default=1)
    a = ap.parse_args(argv)
    # must be set before yade (libgomp) is imported
    os.environ["OMP_NUM_THREADS"] = str(a.threads)
    with open(a.scene) as f:
        scene = json.load(f)
    write_json_atomic(a.out, run_in_yade(scene, a.threads), strict=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
