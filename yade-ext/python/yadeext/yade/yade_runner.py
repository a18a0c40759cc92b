"""Run a backend-neutral scene description (see scene_description.py) in YADE.

Usage from any Python (no yade import in the caller)::

    from yadeext.yade.yade_runner import run_yade
    result = run_yade(desc, threads=1)   # yadeext.yade.worker in a subprocess under YADE's python3

This is the caller side: it validates the description once, checks that YADE can run it
(yadeext.description.yade_profile), resolves it into YADE's terms (yade_scene: friction angles,
MatchMaker rows, a plane as its two facets, DMT's gamma, the moment law's krot/eta) and starts the
worker (yadeext.yade.worker, or yadeext.yade.yade_staged for a staged run) under Debian's python3
with YADE's module path. The worker builds exactly that scene; it never loads the compiled engine.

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
import shutil
import subprocess
import tempfile
import threading

from yadeext.description import scene_description as sd
from yadeext.description.yade_profile import (UnsupportedPhysicsError, check_supported, plane_facet_vertices,
                                              yade_dmt_gamma, yade_rolling)
from yadeext.yade.worker import CONVENTIONS

__all__ = ["run_yade", "run_yade_flow", "yade_scene", "run_worker", "yade_environment", "WorkerError",
           "UnsupportedPhysicsError", "check_supported", "yade_dmt_gamma", "yade_rolling", "CONVENTIONS",
           "YADE_PYTHON", "YADE_PYPATH"]

YADE_PYTHON = os.environ.get("YADEEXT_YADE_PYTHON", "/usr/bin/python3")
YADE_PYPATH = os.environ.get("YADEEXT_YADE_PYPATH", "/usr/lib/x86_64-linux-gnu/yade-double/py")
# yade-ext/python: the worker imports yadeext (its light __init__, util and the worker modules) from here
_PACKAGE_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


class WorkerError(RuntimeError):
    """The YADE process failed: its exit code and the last lines it wrote to stderr."""

    def __init__(self, message, returncode, stderr_lines):
        super().__init__(message)
        self.returncode = returncode
        self.stderr_lines = stderr_lines


def yade_scene(desc):
    """A validated description resolved into what YADE builds (the worker's input, JSON-able):
    FrictMat per material (frictionAngle = atan(mu) of the material's self pair, else of its first
    pair: never used by the law, the MatchMakers cover every pair), per-pair restitution and friction
    angle, the spheres, every wall as facets, DMT's gamma and the moment law's settings. Raises
    UnsupportedPhysicsError for physics YADE lacks."""
    check_supported(desc)
    materials = []
    for m in desc["materials"]:
        it = sd.interaction_for(desc, m["name"], m["name"])
        if it is None:
            it = next((x for x in desc["interactions"] if m["name"] in x["materials"]), None)
        mu = it["friction_static"] if it is not None else 0.0
        materials.append({"name": m["name"], "density": m["density"], "young_modulus": m["young_modulus"],
                          "poisson_ratio": m["poisson_ratio"], "friction_angle": math.atan(mu)})
    pairs = [{"materials": list(it["materials"]), "restitution": it["restitution"],
              "friction_angle": math.atan(it["friction_static"])} for it in desc["interactions"]]
    walls = []
    for w in desc["walls"]:
        facets = (plane_facet_vertices(w) if w["type"] == "plane"
                  else [[w["vertices"][q] for q in t] for t in w["triangles"]])
        walls.append({"material": w["material"], "facets": [[list(c) for c in t] for t in facets]})
    return {"gravity": desc["gravity"], "dt": desc["dt"], "materials": materials, "pairs": pairs,
            "spheres": desc["spheres"], "walls": walls, "gamma": yade_dmt_gamma(desc),
            "rolling": yade_rolling(desc), "run": desc["run"]}


def yade_environment(threads):
    """Environment for a YADE subprocess: YADE's module path and this package's root (for the
    worker's yadeext imports; the package's __init__ loads nothing compiled), no venv or user-site
    leakage, OMP_NUM_THREADS = threads."""
    env = dict(os.environ)
    for k in ("PYTHONHOME", "PYTHONSTARTUP", "PYTHONUSERBASE", "VIRTUAL_ENV"):
        env.pop(k, None)
    env["PYTHONPATH"] = YADE_PYPATH + os.pathsep + _PACKAGE_ROOT
    env["OMP_NUM_THREADS"] = str(int(threads))
    env["PYTHONNOUSERSITE"] = "1"
    return env


def run_worker(module, payload, threads=1, timeout=None, workdir=None, keep=False, on_line=None,
               args=()):
    """Run ``python3 -m yadeext.yade.<module> input.json output.json --threads N [args]`` under
    YADE's interpreter; return the output dict. on_line(line): every line the worker writes to stderr
    (its progress), as it comes. A worker that fails raises WorkerError; one that runs longer than
    timeout seconds is killed (TimeoutError). workdir holds input.json/output.json (a temporary
    folder by default, removed afterwards unless keep=True)."""
    threads = int(threads)
    if threads < 1:
        raise ValueError("threads must be >= 1, got %r" % threads)
    own = workdir is None
    workdir = tempfile.mkdtemp(prefix="yadeext_") if own else workdir
    os.makedirs(workdir, exist_ok=True)
    in_path, out_path = os.path.join(workdir, "input.json"), os.path.join(workdir, "output.json")
    with open(in_path, "w") as f:
        json.dump(payload, f)
    cmd = [YADE_PYTHON, "-m", "yadeext.yade." + module, in_path, out_path, "--threads", str(threads), *args]
    tail = []
    try:
        p = subprocess.Popen(cmd, env=yade_environment(threads), stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, text=True, cwd=workdir)

        def read():
            for line in p.stderr:
                tail.append(line)
                del tail[:-200]
                if on_line is not None:
                    on_line(line)
        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        try:
            rc = p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
            raise TimeoutError("YADE run exceeded %s s: %s" % (timeout, " ".join(cmd))) from None
        finally:
            reader.join(timeout=10)
        if rc != 0:
            raise WorkerError("YADE run failed (rc=%d): %s\n--- stderr tail ---\n%s"
                              % (rc, " ".join(cmd), "".join(tail)[-4000:]), rc, list(tail))
        with open(out_path) as f:
            return json.load(f)
    finally:
        if own and not keep:
            shutil.rmtree(workdir, ignore_errors=True)


# adhesion models the extension adds to YADE (yadeext.yade.adhesion_extension); DMT stays YADE's own
EXTENSION_ADHESION_MODELS = ("jkr", "constant", "linear")


def extension_split(desc):
    """(the description without the adhesion the extension adds, the extension's spec) for a
    validated description: every interaction whose adhesion block is one of
    EXTENSION_ADHESION_MODELS gets {"model": "none"} in the first (what YADE itself runs) and an
    entry in the second (materials, model, work of adhesion w = 2 gamma, the distance model's
    parameters). UnsupportedPhysicsError for such adhesion on a particle-wall pair (the extension
    handles sphere-sphere pairs only)."""
    import copy
    base = copy.deepcopy(desc)
    wall_materials = {w["material"] for w in desc.get("walls", [])}
    sphere_materials = set(desc["spheres"]["materials"])
    pairs = []
    for it in base["interactions"]:
        blk = it.get("adhesion") or {"model": "none"}
        if blk["model"] not in EXTENSION_ADHESION_MODELS:
            continue
        a, b = it["materials"]
        if {a, b} & wall_materials or not {a, b} <= sphere_materials:
            raise UnsupportedPhysicsError(
                "interaction %s: the YADE adhesion extension handles sphere-sphere pairs only; this pair "
                "meets a wall (%s adhesion on a particle-wall pair runs on the native engine)" % (it["materials"], blk["model"]))
        entry = {"materials": [a, b], "model": blk["model"]}
        if blk["model"] == "jkr":
            entry.update(work_of_adhesion=2.0 * blk["surface_energy"], break_control="displacement")
        else:
            key = sd.ADHESION_FRACTION_KEYS[blk["model"]][0]
            entry.update(adhesive_distance=blk["adhesive_distance"], **{key: blk[key]})  # AdhesionParams' names
        pairs.append(entry)
        it["adhesion"] = {"model": "none"}
    return base, ({"pairs": pairs} if pairs else None)


def run_yade(desc, threads=1, timeout=None, workdir=None, keep=False, adhesion_extension=False,
             record_extension_forces=False):
    """Run `desc` in YADE in a subprocess; return the output dict (see the module docstring).

    threads: OpenMP threads (OMP_NUM_THREADS, like yade -j).  timeout: seconds or None.
    workdir: where input.json/output.json are written (a temporary folder by default, removed
    unless keep=True).  Raises ValueError for a bad description, UnsupportedPhysicsError for
    physics YADE lacks (before anything runs), WorkerError if YADE fails.

    adhesion_extension=True: JKR and the adhesive-distance models run on YADE through the extension
    (yadeext.yade.adhesion_extension, a PyRunner calling the project's kernels every step);
    record_extension_forces adds each frame's extension force per sphere ("adhesion_extension_force").
    """
    desc = sd.validated(desc)
    ext = None
    if adhesion_extension:
        desc, ext = extension_split(desc)
    scene = yade_scene(desc)
    if ext is not None:
        ext["record_forces"] = bool(record_extension_forces)
        scene["adhesion_extension"] = ext
    return run_worker("worker", scene, threads=threads, timeout=timeout, workdir=workdir, keep=keep,
                      on_line=None)


def run_yade_flow(desc, flow, threads=1, timeout=None, workdir=None, keep=False, on_line=None, quiet=True):
    """Run a continuous-flow scene in YADE (yadeext.yade.flow_worker): the description's walls and
    contact laws, its spheres inserted by ``flow["schedule"]`` (the description lists them so that
    their materials are checked and the pairs that can meet are known; none is present at t = 0),
    belts, imposed rotations, turning surfaces, torque records and sinks as flow_worker's docstring says. Raises ValueError for a bad
    description, UnsupportedPhysicsError for physics YADE lacks (before anything runs), WorkerError
    if YADE fails. Returns the worker's output (per-chunk series, sink records, cost)."""
    desc = sd.validated(desc)
    scene = yade_scene(desc)
    n_walls = len(scene["walls"])
    for key in ("belts", "rotations", "surface_rotations", "torques"):
        for b in flow.get(key, []):
            if not (isinstance(b.get("wall"), int) and 0 <= b["wall"] < n_walls):
                raise ValueError("flow.%s: wall %r is not a wall index of the description (0..%d)"
                                 % (key, b.get("wall"), n_walls - 1))
    return run_worker("flow_worker", {"scene": scene, "flow": flow}, threads=threads, timeout=timeout,
                      workdir=workdir, keep=keep, on_line=on_line, args=() if not quiet else ("--quiet",))
