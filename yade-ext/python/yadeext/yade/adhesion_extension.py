"""Adhesion on YADE's integrator: the project's JKR and adhesive-distance laws added to a YADE scene.

YADE 2023.02a takes no compiled plugins here (Debian ships no headers), so the extension sits at
the level YADE exposes: a ``PyRunner`` run every step between the InteractionLoop and the
NewtonIntegrator. At each step it

1. reads the sphere positions (one Python loop over the bodies: a verification path, not a
   production one; docs/validation.md gives its cost per step);
2. finds every sphere pair within contact + the model's interaction gap (SciPy's cKDTree);
3. asks the project's C++ kernel (``_yadeext.adhesive_normal_batch``: contact/adhesion.hpp's
   ``adhesive_normal``, the function the native engine calls) for each pair's normal force, with the
   JKR "attached" history kept here per pair;
4. adds, along the centre line, the model's force minus the Hertz force YADE's Mindlin law already
   applies (kno uN^1.5, kno = 4/3 E* sqrt(R*), only while the spheres overlap, exactly when YADE has
   the interaction): ``O.forces.addF`` on both spheres, equal and opposite.

So a YADE scene runs Hertz-Mindlin + JKR (or constant / linear adhesive distance) with YADE's own
tangential law, damping and integrator. What differs from the native engine, by construction:
YADE's Coulomb limit is mu times its Hertz normal force (the native JKR law uses mu (F + 2 F_c));
YADE's viscous damping uses the Hertz stiffness (the native adhesive pairs use the "exact" dashpot
on the JKR stiffness 2 E* a); a pair held apart by JKR beyond contact has no tangential spring in
YADE (nor natively: no contact area). Sphere-sphere pairs only: an adhesive particle-wall pair is
refused by yade_runner before anything runs.

This module runs inside YADE's interpreter (yadeext.yade.worker) and loads the compiled engine
module there: the only place it does.
"""
import math
import time

import numpy as np

__all__ = ["AdhesionExtension", "install"]


def _effective_modulus(E1, nu1, E2, nu2):
    return 1.0 / ((1.0 - nu1 ** 2) / E1 + (1.0 - nu2 ** 2) / E2)


class AdhesionExtension:
    """The per-step adhesion pass of one YADE scene (install() builds it and adds its PyRunner)."""

    def __init__(self, scene, sphere_ids):
        from yadeext import _yadeext
        self._kernel = _yadeext
        spec = scene["adhesion_extension"]
        mats = {m["name"]: m for m in scene["materials"]}
        names = sorted(mats)
        index = {n: k for k, n in enumerate(names)}
        sp = scene["spheres"]
        self.ids = list(sphere_ids)
        self.radius = np.asarray(sp["radii"], dtype=float)
        self.material = np.array([index[m] for m in sp["materials"]], dtype=np.int64)
        density = np.array([mats[n]["density"] for n in names])
        self.mass = density[self.material] * 4.0 / 3.0 * math.pi * self.radius ** 3
        g = float(np.linalg.norm(scene["gravity"]))
        self.gravity = g if g > 0.0 else 9.81   # a zero-g scene: the kernel's nominal 9.81
        self.pairs = {}
        self.gap_max = 0.0
        r_big = float(self.radius.max())
        for p in spec["pairs"]:
            a, b = sorted(index[m] for m in p["materials"])
            ma, mb = mats[names[a]], mats[names[b]]
            prm = _yadeext.AdhesionParams()
            prm.model = p["model"]
            prm.work_of_adhesion = p.get("work_of_adhesion", 0.0)
            prm.break_control = p.get("break_control", "displacement")
            prm.adhesive_distance = p.get("adhesive_distance", 0.0)
            prm.force_fraction = p.get("force_fraction", 0.0)
            prm.stiffness_fraction = p.get("stiffness_fraction", 0.0)
            E = _effective_modulus(ma["young_modulus"], ma["poisson_ratio"], mb["young_modulus"], mb["poisson_ratio"])
            # the interaction range grows with R* (JKR): the largest R* of the scene bounds it
            gap = _yadeext.adhesion_interaction_gap(prm, 0.5 * r_big, E)
            self.pairs[(a, b)] = (prm, E, gap)
            self.gap_max = max(self.gap_max, gap)
        # twice the gap: an attached pair that stepped past its break is still found, and detached by the kernel
        self.reach = 2.0 * r_big + 2.0 * self.gap_max
        # spheres fixed in place (blocked in every direction, at rest) are read once, not every step
        blocked = sp.get("blocked_dofs") or [""] * len(self.ids)
        vel = np.asarray(sp.get("velocities") or np.zeros((len(self.ids), 3)), dtype=float)
        self.fixed = np.array([set(b) >= set("xyz") and not np.any(v) for b, v in zip(blocked, vel)], dtype=bool)
        self.moving = np.flatnonzero(~self.fixed)
        self.fixed_pos = np.asarray(sp["centers"], dtype=float)
        self.attached = np.zeros(0, dtype=np.int64)   # sorted keys i * n + j of the attached JKR pairs
        self.last_force = np.zeros((len(self.ids), 3))
        self.record_forces = bool(spec.get("record_forces", False))
        self.released_J = 0.0
        self.steps = 0
        self.pass_time_s = 0.0
        self.max_pairs = 0

    def step(self):
        from scipy.spatial import cKDTree
        from yade import O, Vector3
        t0 = time.perf_counter()
        bodies = O.bodies
        pos = self.fixed_pos.copy()
        if len(self.moving):
            pos[self.moving] = [tuple(bodies[self.ids[k]].state.pos) for k in self.moving]
        cand = cKDTree(pos).query_pairs(self.reach, output_type="ndarray")
        force = np.zeros_like(pos)
        if len(cand):
            i, j = cand[:, 0], cand[:, 1]
            d = pos[j] - pos[i]
            dist = np.sqrt(np.einsum("ij,ij->i", d, d))
            overlap = self.radius[i] + self.radius[j] - dist
            ma, mb = self.material[i], self.material[j]
            lo, hi = np.minimum(ma, mb), np.maximum(ma, mb)
            added = []
            keys = i.astype(np.int64) * len(self.ids) + j
            held = np.isin(keys, self.attached, assume_unique=False) if len(self.attached) \
                else np.zeros(len(cand), dtype=bool)
            still = []
            for (a, b), (prm, E, gap) in self.pairs.items():
                # in range, or attached (a JKR pair just past its break must be told so by the kernel)
                sel = np.flatnonzero((lo == a) & (hi == b) & ((overlap > -gap - 1e-15) | held))
                if not len(sel):
                    continue
                ii, jj = i[sel], j[sel]
                R = self.radius[ii] * self.radius[jj] / (self.radius[ii] + self.radius[jj])
                att = held[sel].astype(np.int64)
                mref = np.minimum(self.mass[ii], self.mass[jj])
                res = self._kernel.adhesive_normal_batch(prm, E, R, overlap[sel], att, mref, self.gravity)
                ov = overlap[sel]
                # what YADE's Mindlin law applies itself: Hertz while the spheres overlap
                hertz = np.where(ov > 0.0, 4.0 / 3.0 * E * np.sqrt(R) * np.clip(ov, 0.0, None) ** 1.5, 0.0)
                df = res["force"] - hertz
                n = d[sel] / dist[sel, None]
                f = df[:, None] * n                     # on j (repulsive > 0 pushes j away from i)
                np.add.at(force, jj, f)
                np.add.at(force, ii, -f)
                self.released_J += float(res["released"].sum())
                still.append(keys[sel][np.asarray(res["attached"]) != 0])
                added.append(len(sel))
            self.max_pairs = max(self.max_pairs, sum(added))
            # the attached pairs now (a pair that left the search radius is beyond any break distance)
            self.attached = np.unique(np.concatenate(still)) if still else np.zeros(0, dtype=np.int64)
        else:
            self.attached = np.zeros(0, dtype=np.int64)
        moving = np.flatnonzero(np.any(force != 0.0, axis=1))
        for k in moving:
            O.forces.addF(self.ids[k], Vector3(*force[k]))
        if self.record_forces:
            self.last_force = force
        self.steps += 1
        self.pass_time_s += time.perf_counter() - t0

    def summary(self):
        return {"pairs": [{"materials_index": list(k), "model": v[0].model, "interaction_gap_m": v[2]}
                          for k, v in self.pairs.items()],
                "steps": self.steps, "pass_time_s": self.pass_time_s,
                "pass_time_per_step_s": self.pass_time_s / self.steps if self.steps else None,
                "max_pairs_in_range": self.max_pairs, "released_J": self.released_J,
                "attached_at_end": int(len(self.attached))}


def install(scene, sphere_ids):
    """Build the extension for the scene in O and put its PyRunner between the InteractionLoop and
    the NewtonIntegrator (every step). Returns the AdhesionExtension."""
    import __main__
    from yade import O, PyRunner
    ext = AdhesionExtension(scene, sphere_ids)
    # PyRunner runs its command in __main__'s namespace
    __main__._yadeext_adhesion_extension = ext
    engines = list(O.engines)
    engines.insert(len(engines) - 1, PyRunner(command="_yadeext_adhesion_extension.step()", iterPeriod=1, initRun=True,
                                              label="yadeext_adhesion"))
    O.engines = engines
    return ext
