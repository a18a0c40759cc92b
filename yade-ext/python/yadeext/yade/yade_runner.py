"""Run a backend-neutral scene description (see scene_description.py) in YADE.

Script usage (YADE's Python module only imports under Debian's interpreter)::

    PYTHONPATH=/usr/lib/x86_64-linux-gnu/yade-double/py /usr/bin/python3 \
        yade-ext/python/yadeext/yade_runner.py scene.json out.json [--threads N]

Module usage from any Python (no yade import in the caller)::

    from yadeext.yade_runner import run_yade
    result = run_yade(desc, threads=1)   # runs this file in a subprocess

What is built (YADE 2023.02a):
  * one FrictMat per material (young, poisson, density, frictionAngle=atan(mu of the
    material's self pair, else of its first pair)); per-pair friction angle and
    restitution always go through MatchMakers covering every material pair that
    can meet, so the material's own frictionAngle is never used by the contact law;
  * spheres via utils.sphere (mass and inertia from density); velocities, angular
    velocities, blockedDOFs set on the state.  A sphere with all six DOFs blocked
    ("xyzXYZ") is made non-dynamic (like utils.sphere(fixed=True)), so that the
    damping mass of its contacts is the other body's mass, as for a wall;
  * a plane wall as two fixed facets: the first is a right triangle with corners
    p+h(-u-v), p+h(3u-v), p+h(-u+3v) that contains the whole square |s|,|t|<=h
    around the plane point p (u, v in-plane unit axes, h=half_size), the second
    completes the square [-h,3h]^2.  Their shared edge touches the half_size square
    only at its corner p+h(u+v), so a sphere inside the square sees exactly one
    facet (a square split along its diagonal would give two contacts, i.e. double
    force, for a sphere on the diagonal).  The facets extend beyond half_size on the
    +u/+v side;
  * a mesh wall as one fixed facet per triangle (a sphere on a shared edge or vertex
    touches several facets and gets one contact per facet);
  * engines: ForceResetter, InsertionSortCollider([Bo1_Sphere_Aabb, Bo1_Facet_Aabb]),
    InteractionLoop([Ig2_Sphere_Sphere_ScGeom, Ig2_Facet_Sphere_ScGeom(hertzian=True)],
    [Ip2_FrictMat_FrictMat_MindlinPhys(en=MatchMaker, es=MatchMaker, frictAngle=MatchMaker)],
    [Law2_ScGeom_MindlinPhys_Mindlin]), NewtonIntegrator(damping=0, gravity=g);
    O.dt = desc["dt"] (no time-stepper);
  * DMT adhesion (interaction block {"model": "dmt", "surface_energy": gamma}):
    Ip2_FrictMat_FrictMat_MindlinPhys(..., gamma=gamma), which sets adhesionForce =
    4 pi R* gamma (gamma per surface, w = 2 gamma), and
    Law2_ScGeom_MindlinPhys_Mindlin(includeAdhesion=True): Fn = kno uN^1.5 - adhesionForce
    for uN >= 0, the contact erased at uN < 0, the viscous part capped at adhesionForce
    under net tension, Coulomb limit tan(phi) (adhesionForce + |Fn|).  YADE's gamma is one
    scalar of the Ip2 functor and includeAdhesion one flag of the law, so every material
    pair that can meet must carry the same DMT block.
  * rolling_model "yade" (rolling_friction eta, rolling_stiffness k_r):
    Ip2_FrictMat_FrictMat_MindlinPhys(..., krot=k_r, eta=eta) (ktwist left at its default 0)
    and Law2_ScGeom_MindlinPhys_Mindlin(includeMoment=True): bending moment
    M = rotate(M) - krot (w2 - w1)_bend dt capped at eta Rmean |phys.normalForce|, Rmean =
    (refR1 + refR2)/2 (two spheres: the mean radius; a hertzian facet has refR1 = 1e8 r),
    -M on id1, +M on id2.  krot and eta are single values of the Ip2 functor and
    includeMoment one flag of the law, so every material pair that can meet must carry
    rolling "yade" with the same (k_r, eta).

Physics YADE lacks raises UnsupportedPhysicsError (never a substitute):
friction_dynamic != friction_static, rolling_model "A" or "C", any flat adhesion key
(except adhesion_model "none"; YADE has no JKR and no adhesive-distance model), the
adhesion blocks "jkr", "constant" and "linear" (no JKR, no adhesive-distance law), DMT
on only some of the pairs that can meet or with different surface energies per pair, and
rolling "yade" on only some of those pairs or with different (k_r, eta) per pair.

Output JSON::

    {"engine": "yade", "yade_version": ..., "threads": N, "dt": ..., "steps": ...,
     "record_every": ..., "n_spheres": ..., "sphere_body_ids": [...],
     "wall_facet_body_ids": [[...], ...], "wall_time_s": ..., "conventions": {...},
     "frames": [{"step": k, "time": t, "positions": [[x,y,z],...],
                 "velocities": [...], "angular_velocities": [...],
                 "contacts": [{"id1": .., "id2": .., "body1": {"sphere": i} or
                               {"wall": w, "facet": f}, "body2": {...},
                               "normal_force": [..], "shear_force": [..],
                               "overlap": d, "normal": [..], "contact_point": [..],
                               "is_sliding": bool, "adhesion_force": F_ad,
                               "rolling_moment": [..], "max_bend_pl": eta Rmean},
                              ...]}, ...],
     "adhesion": {"gamma": ..., "includeAdhesion": bool},
     "rolling": {"includeMoment": bool, "krot": ..., "ktwist": ..., "eta": ...}}

Conventions (YADE's own, recorded in "conventions"): "normal" points from body1 to
body2; normal_force and shear_force are the forces acting ON body2 (body1 gets the
opposite); for sphere-facet contacts body1 is always the facet.  normal_force is
phys.normalForce, which already includes the viscous damping term; shear_force is
phys.shearForce (elastic minus viscous while sticking, elastic capped at
mu*|Fn| while sliding); rolling_moment is phys.momentBend + phys.momentTwist, the
moment acting ON body2 (body1 gets the opposite; zero without includeMoment).  Frame k is taken after k calls of the time step: positions
are x(t_k), velocities are the leapfrog mid-step values v(t_k - dt/2), and the
contact forces were computed from the positions of frame k-1 (x(t_k - dt)).  Frame 0
is the initial state and has no contacts yet (YADE has not run InteractionLoop).
"""

import json
import math
import os
import subprocess
import sys
import tempfile
import time

if __package__:
    from yadeext.description import scene_description as sd
else:
    # Run as a plain script (inside YADE's interpreter): load the sibling module by path,
    # so the yadeext package __init__ (which imports the compiled engine _yadeext) is never
    # imported into the YADE process.
    import importlib.util as _ilu
    _spec = _ilu.spec_from_file_location(
        "_yadeext_scene_description",
        os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "description",
                     "scene_description.py"))
    sd = _ilu.module_from_spec(_spec)
    _spec.loader.exec_module(sd)

YADE_PYTHON = os.environ.get("YADEEXT_YADE_PYTHON", "/usr/bin/python3")
YADE_PYPATH = os.environ.get("YADEEXT_YADE_PYPATH", "/usr/lib/x86_64-linux-gnu/yade-double/py")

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


class UnsupportedPhysicsError(ValueError):
    """The scene asks for physics YADE's Hertz-Mindlin setup cannot reproduce."""


def check_supported(desc):
    """Raise UnsupportedPhysicsError if YADE cannot run this (validated) scene as asked."""
    for i, it in enumerate(desc.get("interactions", [])):
        f = "interactions[%d] %s" % (i, it["materials"])
        mu_s, mu_d = it["friction_static"], it.get("friction_dynamic", it["friction_static"])
        if abs(mu_s - mu_d) > 1e-12 * max(abs(mu_s), abs(mu_d), 1.0):
            raise UnsupportedPhysicsError(
                "%s: friction_dynamic (%r) != friction_static (%r); YADE's "
                "Law2_ScGeom_MindlinPhys_Mindlin has a single Coulomb coefficient"
                % (f, mu_d, mu_s))
        rm = it.get("rolling_model", "none")
        if rm not in ("none", "yade"):
            raise UnsupportedPhysicsError(
                "%s: rolling_model %r is not available in YADE (Mindlin's includeMoment "
                "is a constant-stiffness bending/twisting spring, neither EDEM type A "
                "nor EPSD type C; rolling_model 'yade' is that spring)" % (f, rm))
        for k in sd.ADHESION_KEYS:
            if k in it and not (k == "adhesion_model" and it[k] == "none"):
                raise UnsupportedPhysicsError(
                    "%s: adhesion key %r=%r is not supported by the YADE runner (YADE's "
                    "Mindlin has only DMT via includeAdhesion/gamma and no JKR; give DMT as "
                    "the block \"adhesion\": {\"model\": \"dmt\", \"surface_energy\": "
                    "gamma})" % (f, k, it[k]))
        blk = it.get("adhesion") or {"model": "none"}
        if blk.get("model") in ("constant", "linear"):
            raise UnsupportedPhysicsError(
                "%s: adhesion model %r (adhesive distance %r m) is not available in YADE: YADE has "
                "no adhesive-distance law (Rocky-style constant/linear attraction across a gap; "
                "its Mindlin law has only DMT via includeAdhesion/gamma); run it with the native "
                "runner (native_runner.run_native(desc, parity=None))"
                % (f, blk["model"], blk.get("adhesive_distance")))
    yade_dmt_gamma(desc)
    yade_rolling(desc)


def yade_rolling(desc):
    """YADE's moment-law settings for a (validated) description: None without rolling, else
    {"krot": k_r, "eta": eta}, the one rolling "yade" setting every pair that can meet carries.
    Raises UnsupportedPhysicsError for rolling "yade" on some pairs only or for differing
    (k_r, eta) (YADE's krot and eta are single values of Ip2_FrictMat_FrictMat_MindlinPhys
    and includeMoment one flag of Law2_ScGeom_MindlinPhys_Mindlin)."""
    roll = {}
    for a, b in sd.material_pairs_needed(desc):
        it = sd.interaction_for(desc, a, b)
        if it is None or it.get("rolling_model", "none") == "none":
            roll[(a, b)] = None
        else:
            roll[(a, b)] = (it["rolling_model"], float(it.get("rolling_stiffness", 0.0)),
                            float(it.get("rolling_friction", 0.0)))
    if all(v is None for v in roll.values()):
        return None
    if len(set(roll.values())) != 1:
        raise UnsupportedPhysicsError(
            "rolling differs between the material pairs that can meet (%s); YADE's "
            "Ip2_FrictMat_FrictMat_MindlinPhys has one krot and one eta and Law2_ScGeom_"
            "MindlinPhys_Mindlin one includeMoment flag for all pairs" % ", ".join(
                "%s-%s: %s" % (a, b, "none" if v is None else
                               "%s k_r=%r eta=%r" % v) for (a, b), v in sorted(roll.items())))
    rm, k_r, eta = next(iter(roll.values()))
    if rm != "yade":
        raise UnsupportedPhysicsError("rolling_model %r is not available in YADE" % rm)
    return {"krot": k_r, "eta": eta}


def yade_dmt_gamma(desc):
    """YADE's Ip2 gamma for a (validated) description: 0.0 without adhesion, else the one
    per-surface energy that every pair that can meet carries.  Raises
    UnsupportedPhysicsError for DMT on some pairs only or for differing energies (YADE's
    gamma is a single scalar of Ip2_FrictMat_FrictMat_MindlinPhys)."""
    blocks = {}
    for a, b in sd.material_pairs_needed(desc):
        it = sd.interaction_for(desc, a, b)
        blocks[(a, b)] = sd.adhesion_of(it) if it is not None else {"model": "none"}
    kinds = set(json.dumps(v, sort_keys=True) for v in blocks.values())
    if not any(v["model"] != "none" for v in blocks.values()):
        return 0.0
    if len(kinds) != 1:
        raise UnsupportedPhysicsError(
            "adhesion differs between the material pairs that can meet (%s); YADE's "
            "Ip2_FrictMat_FrictMat_MindlinPhys has one gamma and Law2_ScGeom_MindlinPhys_"
            "Mindlin one includeAdhesion flag for all pairs"
            % ", ".join("%s-%s: %s" % (a, b, v) for (a, b), v in sorted(blocks.items())))
    blk = next(iter(blocks.values()))
    if blk["model"] != "dmt":
        raise UnsupportedPhysicsError(
            "adhesion model %r is not available in YADE's Mindlin law (only DMT via "
            "includeAdhesion/gamma; YADE has no JKR and no adhesive-distance law)" % blk["model"])
    return float(blk["surface_energy"])


# --------------------------------------------------------------------------------------
# caller side (no yade import)

def yade_environment(threads):
    """Environment for a YADE subprocess: Debian's YADE module path only (our scripts load their
    sibling modules by path), no venv/user-site leakage, OMP_NUM_THREADS = threads."""
    env = dict(os.environ)
    for k in ("PYTHONHOME", "PYTHONSTARTUP", "PYTHONUSERBASE", "VIRTUAL_ENV"):
        env.pop(k, None)
    env["PYTHONPATH"] = YADE_PYPATH
    env["OMP_NUM_THREADS"] = str(int(threads))
    env["PYTHONNOUSERSITE"] = "1"
    return env


def run_yade(desc, threads=1, timeout=None, workdir=None, keep=False):
    """Run `desc` in YADE in a subprocess; return the output dict (see module doc).

    threads: OpenMP threads (OMP_NUM_THREADS, like yade -j).  timeout: seconds or None.
    workdir: where scene.json/out.json are written (temporary dir by default, removed
    unless keep=True).
    """
    desc = sd.validate(desc)
    check_supported(desc)
    threads = int(threads)
    if threads < 1:
        raise ValueError("threads must be >= 1, got %r" % threads)
    tmp = None
    if workdir is None:
        tmp = tempfile.mkdtemp(prefix="yadeext_")
        workdir = tmp
    os.makedirs(workdir, exist_ok=True)
    scene_path = os.path.join(workdir, "scene.json")
    out_path = os.path.join(workdir, "out.json")
    with open(scene_path, "w") as f:
        json.dump(desc, f)
    env = yade_environment(threads)
    cmd = [YADE_PYTHON, os.path.abspath(__file__), scene_path, out_path,
           "--threads", str(threads)]
    try:
        p = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout,
                           cwd=workdir)
        if p.returncode != 0:
            tail = (p.stderr or "")[-4000:]
            for line in tail.splitlines():
                if line.startswith("UnsupportedPhysicsError:"):
                    raise UnsupportedPhysicsError(line.split(":", 1)[1].strip())
            raise RuntimeError("YADE run failed (rc=%d): %s\n--- stderr tail ---\n%s"
                               % (p.returncode, " ".join(cmd), tail))
        with open(out_path) as f:
            return json.load(f)
    finally:
        if tmp is not None and not keep:
            for fn in ("scene.json", "out.json"):
                try:
                    os.remove(os.path.join(tmp, fn))
                except OSError:
                    pass
            try:
                os.rmdir(tmp)
            except OSError:
                pass


# --------------------------------------------------------------------------------------
# YADE side (runs under /usr/bin/python3 with yade on PYTHONPATH)

def _plane_facet_vertices(w):
    p, n, h = w["point"], w["normal"], w["half_size"]
    # in-plane orthonormal axes u, v with u x v = n
    a = [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0]
    d = sum(a[i] * n[i] for i in range(3))
    u = [a[i] - d * n[i] for i in range(3)]
    lu = math.sqrt(sum(c * c for c in u))
    u = [c / lu for c in u]
    v = [n[1] * u[2] - n[2] * u[1], n[2] * u[0] - n[0] * u[2], n[0] * u[1] - n[1] * u[0]]

    def P(s, t):
        return tuple(p[i] + h * (s * u[i] + t * v[i]) for i in range(3))
    return [[P(-1, -1), P(3, -1), P(-1, 3)], [P(3, -1), P(3, 3), P(-1, 3)]]


def build_scene(desc):
    """Build the YADE scene in O (yade must be importable).  Returns id maps."""
    from yade import O, utils, MatchMaker, FrictMat, ForceResetter, InsertionSortCollider, \
        Bo1_Sphere_Aabb, Bo1_Facet_Aabb, InteractionLoop, Ig2_Sphere_Sphere_ScGeom, \
        Ig2_Facet_Sphere_ScGeom, Ip2_FrictMat_FrictMat_MindlinPhys, \
        Law2_ScGeom_MindlinPhys_Mindlin, NewtonIntegrator, Vector3

    desc = sd.validate(desc)
    check_supported(desc)
    gamma = yade_dmt_gamma(desc)
    rolling = yade_rolling(desc)
    O.reset()
    mat_id = {}
    for m in desc["materials"]:
        it = sd.interaction_for(desc, m["name"], m["name"])
        if it is None:
            it = next((x for x in desc["interactions"] if m["name"] in x["materials"]), None)
        mu = it["friction_static"] if it is not None else 0.0
        mat_id[m["name"]] = O.materials.append(FrictMat(
            young=m["young_modulus"], poisson=m["poisson_ratio"], density=m["density"],
            frictionAngle=math.atan(mu), label=m["name"]))
    en_m, fa_m = [], []
    for it in desc["interactions"]:
        a, b = (mat_id[x] for x in it["materials"])
        en_m.append((a, b, it["restitution"]))
        fa_m.append((a, b, math.atan(it["friction_static"])))

    sp = desc["spheres"]
    sphere_ids = []
    for i, (c, r, mn, v, w, bd) in enumerate(zip(sp["centers"], sp["radii"], sp["materials"],
                                                 sp["velocities"], sp["angular_velocities"],
                                                 sp["blocked_dofs"])):
        b = utils.sphere(tuple(c), r, material=mat_id[mn])
        if set(bd) == set("xyzXYZ"):
            b.dynamic = False
        b.state.blockedDOFs = bd
        b.state.vel = Vector3(*v)
        b.state.angVel = Vector3(*w)
        sphere_ids.append(O.bodies.append(b))

    wall_ids = []
    for w in desc["walls"]:
        tris = _plane_facet_vertices(w) if w["type"] == "plane" else \
            [[tuple(w["vertices"][q]) for q in t] for t in w["triangles"]]
        ids = [O.bodies.append(utils.facet(t, material=mat_id[w["material"]], fixed=True))
               for t in tris]
        wall_ids.append(ids)

    ip2_kw, law_kw = {}, {}
    if gamma > 0.0:  # DMT: adhesionForce = 4 pi R* gamma
        ip2_kw["gamma"] = gamma
        law_kw["includeAdhesion"] = True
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
        NewtonIntegrator(damping=0.0, gravity=Vector3(*desc["gravity"])),
    ]
    O.dt = desc["dt"]
    body_map = {}
    for i, bid in enumerate(sphere_ids):
        body_map[bid] = {"sphere": i}
    for wi, ids in enumerate(wall_ids):
        for fi, bid in enumerate(ids):
            body_map[bid] = {"wall": wi, "facet": fi}
    return desc, sphere_ids, wall_ids, body_map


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


def run_in_yade(desc, threads=1):
    """Build and run inside the current (yade-enabled) interpreter; return output dict."""
    from yade import O
    import yade.config
    desc, sphere_ids, wall_ids, body_map = build_scene(desc)
    steps, every = desc["run"]["steps"], desc["run"]["record_every"]
    frames = [record_frame(sphere_ids, body_map)]
    t0 = time.time()
    done = 0
    while done < steps:
        k = min(every, steps - done)
        for _ in range(k):  # O.step() is synchronous; O.run(k, True) polls (~40 ms/call)
            O.step()
        done += k
        frames.append(record_frame(sphere_ids, body_map))
    wall = time.time() - t0
    return {"engine": "yade", "yade_version": str(getattr(yade.config, "version", "?")),
            "threads": int(O.numThreads), "threads_requested": int(threads),
            "dt": desc["dt"], "steps": steps, "record_every": every,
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
            "conventions": CONVENTIONS, "frames": frames}


def main(argv=None):
    import argparse
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scene")
    ap.add_argument("out")
    ap.add_argument("--threads", "-j", type=int, default=1)
    a = ap.parse_args(argv)
    # must be set before yade (libgomp) is imported
    os.environ["OMP_NUM_THREADS"] = str(a.threads)
    try:
        desc = sd.load(a.scene)
        check_supported(desc)
    except UnsupportedPhysicsError as e:
        sys.stderr.write("UnsupportedPhysicsError: %s\n" % e)
        return 3
    except ValueError as e:
        sys.stderr.write("ValueError: %s\n" % e)
        return 2
    write_json_atomic(a.out, run_in_yade(desc, a.threads))
    return 0


def write_json_atomic(path, obj):
    """The YADE-side scripts' output: JSON written to path.tmp, then renamed over path."""
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(obj, f)
    os.replace(tmp, path)


if __name__ == "__main__":
    sys.exit(main())
