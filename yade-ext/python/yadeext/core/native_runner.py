"""Run a backend-neutral scene description (see scene_description.py) on the native engine.

The counterpart of yade_runner.py: the same description dict, the same recorded structure::

    from yadeext.native_runner import build_scene, run_native
    scene = build_scene(desc, parity="yade")     # a yadeext.Scene, not yet run
    result = run_native(desc, parity="yade")     # same keys/frames/contacts as run_yade()

What is built
-------------
* one material per description material (density, E, nu);
* one ``set_interaction`` per description interaction (restitution, friction_static,
  friction_dynamic, rolling_model, rolling_friction).  ``damping_model``:
  parity="yade" forces "yade" (Thornton 2013 polynomial, total normal force clipped at
  >= 0, as Ip2_FrictMat_FrictMat_MindlinPhys + Law2_ScGeom_MindlinPhys_Mindlin) for every
  pair; parity=None uses the ``damping_model`` argument (default "edem", the Scene default).
  Tangential damping is on (YADE: es = en, no shear damping while sliding; ours the same).
  An interaction's adhesion block {"model": "dmt", "surface_energy": gamma} becomes
  ``set_interaction(adhesion_model="dmt", surface_energy=gamma,
  surface_energy_convention="per_surface")`` (w = 2 gamma, F_ad = 4 pi R* gamma, as YADE's
  gamma); {"model": "jkr", ...} likewise (adhesion_model="jkr", break under displacement
  control; parity=None only, YADE has no JKR).  The Rocky-style adhesive-distance blocks
  {"model": "constant", "adhesive_distance": d_a, "force_fraction": f} and {"model":
  "linear", "adhesive_distance": d_a, "stiffness_fraction": f} become
  ``set_interaction(adhesion_model="constant", adhesive_distance=d_a,
  adhesive_force_fraction=f)`` (F = f x the smaller sphere's weight, the sphere's own
  against a wall, while the gap is below d_a) and ``set_interaction(adhesion_model=
  "linear", adhesive_distance=d_a, adhesive_stiffness_fraction=f)``; parity=None only
  (YADE has no adhesive-distance law), with the adhesive pairs' damping as for DMT/JKR
  below.  rolling_model "yade" becomes
  ``set_interaction(rolling_model="yade", rolling_friction=eta, rolling_stiffness=k_r)``
  (YADE's moment law; also with parity="yade", where every pair that can meet must carry
  the same (k_r, eta), as YADE's single krot/eta).  The engine refuses damping "edem" with adhesion: with parity=None and
  damping_model=None an adhesive pair gets "exact" (the others "edem"); an explicit
  damping_model="edem" on an adhesive pair raises ValueError;
* spheres with their velocities, angular velocities and blocked DOFs (``block_dofs``).  A
  sphere with "xyzXYZ" blocked gets the other body's mass as the contact's effective mass,
  as YADE's non-dynamic body does;
* plane walls (``plane_mode``):
    "yade_facets" (default with parity="yade"): a two-triangle mesh with exactly the two
        facets yade_runner builds (corners p+h(-u-v), p+h(3u-v), p+h(-u+3v) and the one
        completing [-h, 3h]^2), so even edge effects match;
    "square" (default otherwise): a two-triangle mesh covering exactly the description's
        square |s|, |t| <= half_size (our mesh contact drops the second contact a shared
        edge would give, so the diagonal does not double the force);
    "infinite": the engine's infinite plane (``add_plane``) -- one-sided: a sphere whose
        centre is behind the plane is in deep contact, unlike the description's two-sided
        finite square;
  a mesh wall as ``add_mesh`` (one contact per touched surface patch: a sphere on a shared
  edge or vertex gets ONE contact, YADE gets one per facet, i.e. up to 2-3x the force --
  not reproduced);
* sphere-wall R* = r (``wall_radius_factor`` = 1; YADE with Ig2_Facet_Sphere_ScGeom(
  hertzian=True) likewise), m* = m;
* dt = desc["dt"] (the engine refuses dt above the smallest Rayleigh time; YADE does not
  check), gravity = desc["gravity"], integrator leapfrog (velocity_verlet only without
  parity), ``threads`` OpenMP threads.

Unsupported (raise UnsupportedPhysicsError, a ValueError): any flat adhesion key other than
adhesion_model "none" (not mapped; use the "adhesion" block).  With parity="yade" also what
YADE's runner refuses (friction_dynamic != friction_static, rolling_model "A"/"C", the JKR,
constant and linear adhesion blocks, DMT on
only some pairs or with per-pair surface energies, rolling "yade" on only some pairs or with
per-pair (k_r, eta)), since the parity scene must be the one
YADE runs; without parity these run natively (model C with the description's rolling_damping, default 0).

Timing conventions (identical to yade_runner's, frame for frame)
----------------------------------------------------------------
Our leapfrog step is, like YADE's NewtonIntegrator: forces from (x(t), v(t - dt/2)) ->
v(t + dt/2) = v(t - dt/2) + a dt -> x(t + dt) = x(t) + v(t + dt/2) dt.  The description's
initial velocity is taken as v(-dt/2) by both engines.  Hence frame k (after k steps,
t_k = k dt) holds positions x(t_k), leapfrog mid-step velocities v(t_k - dt/2) (angular
velocities likewise) and the contacts whose forces were computed from the positions of
frame k-1 (x(t_k - dt)) during step k; frame 0 is the initial state and has no contacts.
The two engines' frames therefore line up by step index with no shift or interpolation.
With integrator="velocity_verlet" (parity=None only) velocities are on-step v(t_k) and
the contacts are those computed from x(t_k) (damping sees the half-kicked velocity).

Contacts (YADE's convention, converted)
---------------------------------------
"normal" points from body1 to body2; normal_force and shear_force act ON body2 (body1 gets
the opposite).  Sphere-sphere: body1 = the lower sphere index i, body2 = j.  Sphere-wall:
body1 = the wall ({"wall": w, "facet": None}: the native engine does not report which
triangle), body2 = the sphere.  normal_force = F_n n including the viscous term (clipped to
>= 0 in "yade"/"exact", may be slightly tensile with "edem"); shear_force = elastic minus
viscous while sticking, the Coulomb-capped elastic force while sliding.  overlap = delta,
contact_point = middle of the overlap, computed from the positions the forces were
computed from (frame k-1), as YADE.  Body ids: id = sphere index, -1 - w for wall w (YADE
ids: spheres first, then facets).
"""

import time

import math

import numpy as np

from yadeext import models
from yadeext._version import __version__
from yadeext.core.scene import Scene
from yadeext.description import scene_description as sd
from yadeext.description.yade_profile import UnsupportedPhysicsError, check_supported, plane_facet_vertices

__all__ = ["build_scene", "run_native", "UnsupportedPhysicsError", "PLANE_MODES",
           "CONVENTIONS"]

PLANE_MODES = ("yade_facets", "square", "infinite")
PARITY_MODES = (None, "yade")

CONVENTIONS = {
    "normal": "unit vector from body1 towards body2 (sphere-sphere: body1 = lower sphere "
              "index; sphere-wall: body1 is the wall)",
    "normal_force": "normal force on body2 incl. viscous damping (body1 gets the opposite); "
                    "clipped to >= 0 along the normal for damping 'yade'/'exact'",
    "shear_force": "tangential force on body2: elastic - viscous while sticking, capped "
                   "elastic while sliding (body1 gets the opposite)",
    "overlap": "delta (> 0 in contact)",
    "rolling_moment": "the rolling spring moment (model C spring, model yade moment) on body2 "
                      "(body1 gets the opposite); zero for rolling none/A",
    "positions": "x(t), t = step*dt",
    "velocities": "leapfrog mid-step velocity v(t - dt/2) (velocity_verlet: v(t))",
    "angular_velocities": "leapfrog mid-step angular velocity w(t - dt/2) (velocity_verlet: w(t))",
    "contact_forces_time": "computed from the positions of the previous frame, i.e. at "
                           "t - dt (velocity_verlet: at t); frame 0 has no contacts",
}


def _square_vertices(w):
    p, n, h = w["point"], w["normal"], w["half_size"]
    # the same in-plane axes as yade_profile.plane_facet_vertices
    a = [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0]
    d = sum(a[i] * n[i] for i in range(3))
    u = np.array([a[i] - d * n[i] for i in range(3)])
    u /= math.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])  # not np.linalg.norm: BLAS rounds by CPU
    v = np.cross(n, u)
    p = np.asarray(p, dtype=float)
    verts = [p + h * (s * u + t * v) for s, t in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    return np.array(verts), np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64)


def _check_native_supported(desc, parity):
    for i, it in enumerate(desc["interactions"]):
        for k in sd.flat_adhesion_keys(it):
            raise UnsupportedPhysicsError(
                "interactions[%d] %s: flat adhesion key %r=%r is not mapped by the "
                "native runner; give the adhesion as the block \"adhesion\": "
                "{\"model\": \"dmt\"|\"jkr\", \"surface_energy\": gamma} or {\"model\": "
                "\"constant\"|\"linear\", \"adhesive_distance\": d_a, \"force_fraction\""
                "|\"stiffness_fraction\": f}" % (i, it["materials"], k, it[k]))
    if parity == "yade":
        try:
            check_supported(desc)
        except UnsupportedPhysicsError as e:
            raise UnsupportedPhysicsError(
                "parity='yade' runs only scenes YADE can run: %s (use parity=None to run it "
                "natively)" % e) from None


def _build(desc, parity="yade", damping_model=None, plane_mode=None, threads=1,
           integrator="leapfrog", wall_contact_per_triangle=False):
    if parity not in PARITY_MODES:
        raise ValueError("parity must be one of %s, got %r" % (list(PARITY_MODES), parity))
    desc = sd.validated(desc)
    _check_native_supported(desc, parity)
    damping_model_arg = damping_model
    if parity == "yade":
        if damping_model not in (None, "yade"):
            raise ValueError("parity='yade' uses damping_model 'yade' for every pair; got "
                             "damping_model=%r (use parity=None for another model)"
                             % (damping_model,))
        if integrator != "leapfrog":
            raise ValueError("parity='yade' needs integrator 'leapfrog' (YADE's "
                             "NewtonIntegrator), got %r" % (integrator,))
        damping_model = "yade"
    elif damping_model is None:
        damping_model = "edem"
    if damping_model not in models.DAMPING:
        raise ValueError("damping_model must be one of %s, got %r"
                         % (sorted(models.DAMPING), damping_model))
    if plane_mode is None:
        plane_mode = "yade_facets" if parity == "yade" else "square"
    if plane_mode not in PLANE_MODES:
        raise ValueError("plane_mode must be one of %s, got %r" % (list(PLANE_MODES), plane_mode))

    scene = Scene(gravity=desc["gravity"])
    for m in desc["materials"]:
        scene.add_material(m["name"], density=m["density"], young_modulus=m["young_modulus"],
                           poisson_ratio=m["poisson_ratio"])
    adhesive_damping = damping_model
    if parity is None and damping_model_arg is None:
        adhesive_damping = "exact"  # the engine refuses "edem" with adhesion
    for it in desc["interactions"]:
        a, b = it["materials"]
        adh = it["adhesion"]
        kw = {}
        dm = damping_model
        if adh["model"] in models.ADHESION.with_parameter("work_of_adhesion"):
            kw = dict(adhesion_model=adh["model"], surface_energy=adh["surface_energy"],
                      surface_energy_convention="per_surface")
            dm = adhesive_damping
        elif adh["model"] in models.ADHESION.with_parameter("adhesive_distance"):
            key, engine_key = sd.ADHESION_FRACTION_KEYS[adh["model"]]
            kw = {"adhesion_model": adh["model"], "adhesive_distance": adh["adhesive_distance"],
                  engine_key: adh[key]}
            dm = adhesive_damping
        if it["rolling_model"] == "yade":
            kw["rolling_stiffness"] = it["rolling_stiffness"]
        if "tangential_model" in it:
            kw["tangential_model"] = it["tangential_model"]
        scene.set_interaction(a, b, restitution=it["restitution"],
                              friction_static=it["friction_static"],
                              friction_dynamic=it["friction_dynamic"],
                              rolling_model=it["rolling_model"],
                              rolling_friction=it["rolling_friction"],
                              rolling_damping=it.get("rolling_damping", 0.0),
                              damping_model=dm, tangential_damping=True, **kw)
    sp = desc["spheres"]
    n = len(sp["radii"])
    ids = scene.add_spheres(np.array(sp["centers"], dtype=float),
                            np.array(sp["radii"], dtype=float), sp["materials"],
                            velocities=np.array(sp["velocities"], dtype=float),
                            angular_velocities=np.array(sp["angular_velocities"], dtype=float))
    assert list(ids) == list(range(n))
    by_mask = {}
    for i, bd in enumerate(sp["blocked_dofs"]):
        if bd:
            by_mask.setdefault("".join(sorted(bd)), []).append(i)
    for bd, idx in by_mask.items():
        scene.block_dofs(np.array(idx, dtype=np.int64), bd)

    wall_ids = []
    for w in desc["walls"]:
        if w["type"] == "plane" and plane_mode == "infinite":
            wid = scene.add_plane(w["point"], w["normal"], w["material"])
        elif w["type"] == "plane" and plane_mode == "square":
            v, t = _square_vertices(w)
            wid = scene.add_mesh(v, t, w["material"])
        elif w["type"] == "plane":
            tris = plane_facet_vertices(w)
            v = np.array([c for tri in tris for c in tri], dtype=float)
            wid = scene.add_mesh(v, np.array([[0, 1, 2], [3, 4, 5]], dtype=np.int64),
                                 w["material"])
        else:
            wid = scene.add_mesh(np.array(w["vertices"], dtype=float),
                                 np.array(w["triangles"], dtype=np.int64), w["material"])
        wall_ids.append(int(wid))
    scene.wall_radius_factor = 1.0
    scene.wall_contact_per_triangle = bool(wall_contact_per_triangle)
    scene.integrator = integrator
    scene.threads = int(threads)
    scene.dt = desc["dt"]
    info = {"desc": desc, "parity": parity, "damping_model": damping_model,
            "adhesive_damping_model": adhesive_damping, "plane_mode": plane_mode, "wall_ids": wall_ids, "integrator": integrator}
    return scene, info


def build_scene(desc, parity="yade", damping_model=None, plane_mode=None, threads=1,
                integrator="leapfrog"):
    """Build (not run) the description on the native engine; return the yadeext.Scene.

    parity: "yade" (damping_model "yade" for every pair, YADE's plane facets, leapfrog) or
    None (damping_model as given, default "edem"; plane_mode default "square").  The
    validated description and the choices made are in ``scene.native_runner_info``.
    Raises ValueError (scene_description.validate) for a bad description and
    UnsupportedPhysicsError for physics the engine (or, with parity, YADE) lacks.
    """
    scene, info = _build(desc, parity, damping_model, plane_mode, threads, integrator)
    scene.native_runner_info = info
    return scene


def _v(x):
    return [float(x[0]), float(x[1]), float(x[2])]


def _record(scene, radii, prev_pos, with_contacts=True):
    pos, vel, avel = scene.positions, scene.velocities, scene.angular_velocities
    contacts = []
    if with_contacts:
        c = scene.contacts()
        for k in range(len(c["i"])):
            i, j = int(c["i"][k]), int(c["j"][k])
            n = np.asarray(c["normal"][k], dtype=float)  # from j (or the wall) to i
            f = np.asarray(c["force"][k], dtype=float)   # total contact force on i
            fn = float(c["normal_force"][k])
            ft = f - fn * n
            d = float(c["overlap"][k])
            cp = prev_pos[i] - (radii[i] - 0.5 * d) * n
            mr = np.asarray(c["rolling_torque"][k], dtype=float)  # rolling spring moment on i
            if j >= 0:  # body1 = sphere i, body2 = sphere j: flip to "on body2", n 1->2
                b1, b2, id1, id2 = {"sphere": i}, {"sphere": j}, i, j
                nrm, fnv, ftv, mrv = -n, -fn * n, -ft, -mr
            else:       # body1 = wall, body2 = sphere i
                w = -1 - j
                b1, b2, id1, id2 = {"wall": w, "facet": None}, {"sphere": i}, j, i
                nrm, fnv, ftv, mrv = n, fn * n, ft, mr
            contacts.append({"id1": id1, "id2": id2, "body1": b1, "body2": b2,
                             "normal_force": _v(fnv), "shear_force": _v(ftv), "overlap": d,
                             "normal": _v(nrm), "contact_point": _v(cp),
                             "is_sliding": bool(c["sliding"][k]), "rolling_moment": _v(mrv)})
        contacts.sort(key=lambda x: (x["id1"], x["id2"]))
    return {"step": int(scene.steps), "time": float(scene.time),
            "positions": [_v(p) for p in pos], "velocities": [_v(p) for p in vel],
            "angular_velocities": [_v(p) for p in avel], "contacts": contacts}


def run_native(desc, parity=None, damping_model=None, plane_mode=None, threads=1,
               integrator="leapfrog", wall_contact_per_triangle=False):
    """Run `desc` on the native engine; return a dict shaped like run_yade()'s output.

    Keys: engine ("yadeext"), version, parity, damping_model, adhesive_damping_model (the
    model of the pairs with an adhesion block), plane_mode, integrator,
    threads, dt, steps, record_every, n_spheres, sphere_body_ids (= sphere indices),
    wall_ids, wall_time_s, conventions, frames.  Frames: see the module docstring (same
    timing and sign conventions as yade_runner; frames line up with YADE's by index).
    parity=None uses damping_model (default "edem"); parity="yade" forces "yade".
    wall_contact_per_triangle=True gives a sphere one contact per triangle within reach, as YADE gives one
    per facet (Scene.wall_contact_per_triangle; off by default, also in parity mode).
    """
    scene, info = _build(desc, parity, damping_model, plane_mode, threads, integrator, wall_contact_per_triangle)
    desc = info["desc"]
    steps, every = desc["run"]["steps"], desc["run"]["record_every"]
    radii = np.asarray(scene.radii, dtype=float)
    frames = [_record(scene, radii, None, with_contacts=False)]
    t0 = time.perf_counter()
    done = 0
    while done < steps:
        k = min(every, steps - done)
        if k > 1:
            scene.run(steps=k - 1)
        prev = scene.positions if integrator == "leapfrog" else None
        scene.run(steps=1)
        if prev is None:
            prev = scene.positions
        done += k
        frames.append(_record(scene, radii, prev))
    wall = time.perf_counter() - t0
    return {"engine": "yadeext", "version": __version__, "parity": parity,
            "damping_model": info["damping_model"],
            "adhesive_damping_model": info["adhesive_damping_model"],
            "plane_mode": info["plane_mode"],
            "integrator": integrator, "threads": int(scene.threads), "dt": desc["dt"],
            "steps": steps, "record_every": every, "n_spheres": len(radii),
            "sphere_body_ids": list(range(len(radii))), "wall_ids": info["wall_ids"],
            "wall_time_s": wall, "conventions": CONVENTIONS, "frames": frames}
