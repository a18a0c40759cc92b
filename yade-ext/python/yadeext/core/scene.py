"""Scene: the Python face of the native engine (set-up, validation, running, state, checkpoints)."""
import json
import math
import time as _time

import numpy as np

from yadeext import models  # first: says how to build a missing compiled module
from yadeext import _yadeext
from yadeext.util import Fields, ProgressLine, atomic_path

SURFACE_ENERGY_CONVENTIONS = ("per_surface", "work_of_adhesion")
_DOF_BITS = {"x": 1, "y": 2, "z": 4, "X": 8, "Y": 16, "Z": 32}


def _check_range(name, value, lo=None, hi=None, lo_open=False, hi_open=False, where="Scene"):
    """An argument of the Scene API: a finite number in the range, else ValueError naming it."""
    return Fields(where, arguments=True).number(name, value, lo, hi, lo_open=lo_open, hi_open=hi_open)


def _engine_number(attr, name, lo, hi, lo_open=False):
    """A Scene property passed to the engine's attribute attr, checked by _check_range(name, ...) on set."""
    def set_(self, v):
        setattr(self._e, attr, _check_range(name, v, lo, hi, lo_open=lo_open))
    return property(lambda self: getattr(self._e, attr), set_)


def _rows(name, a, n=None, cols=3):
    arr = np.asarray(a, dtype=float)
    if arr.ndim == 1 and arr.shape[0] == cols and n in (None, 1):
        arr = arr.reshape(1, cols)
    if arr.ndim != 2 or arr.shape[1] != cols or (n is not None and arr.shape[0] != n):
        want = f"({n if n is not None else 'N'}, {cols})"
        raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains non-finite values")
    return np.ascontiguousarray(arr)


def _vec3(name, v):
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be a finite 3-vector, got {v!r}")
    return a


# Engine.wall_loads's per-triangle integrals, in the order Engine.restore_triangle_loads takes them
_LOAD_KEYS = ("normal_impulse_N_s", "shear_impulse_N_s", "normal_sliding_N_m", "shear_work_J", "impact_energy_J",
              "impacts")


class Scene:
    """A DEM scene of spheres and walls run by the native engine. See docs/python_api.md."""

    def __init__(self, gravity=(0.0, 0.0, -9.81)):
        self._e = _yadeext.Engine()
        self._e.gravity = _vec3("gravity", gravity)
        self._material_ids = {}
        self._mesh_vertices0 = {}
        self._log = []  # set-up calls (not spheres), replayed to restore a checkpoint
        self._log.append(("gravity", {"gravity": list(map(float, gravity))}))

    # ------------------------------------------------------------------ materials
    def add_material(self, name, density, young_modulus, poisson_ratio):
        if not isinstance(name, str) or not name:
            raise ValueError("add_material: name must be a non-empty string")
        if name in self._material_ids:
            raise ValueError(f"add_material: material '{name}' already exists")
        w = f"material '{name}'"
        rho = _check_range("density [kg/m^3]", density, 0, 1e5, lo_open=True, where=w)
        E = _check_range("young_modulus [Pa]", young_modulus, 0, 1e13, lo_open=True, where=w)
        nu = _check_range("poisson_ratio", poisson_ratio, -1, 0.5, lo_open=True, hi_open=True, where=w)
        mid = self._e.add_material(name, rho, E, nu)
        self._material_ids[name] = mid
        self._log.append(("add_material", dict(name=name, density=rho, young_modulus=E, poisson_ratio=nu)))
        return mid

    def material_id(self, m):
        if isinstance(m, str):
            if m not in self._material_ids:
                raise ValueError(f"unknown material '{m}' (known: {sorted(self._material_ids)})")
            return self._material_ids[m]
        m = int(m)
        if m < 0 or m >= len(self._material_ids):
            raise ValueError(f"material id {m} out of range [0, {len(self._material_ids)})")
        return m

    def material_name(self, mid):
        for k, v in self._material_ids.items():
            if v == mid:
                return k
        raise ValueError(f"material id {mid} out of range")

    def set_interaction(self, a, b, restitution, friction_static, friction_dynamic=None, rolling_model="none",
                        rolling_friction=0.0, rolling_damping=0.0, damping_model="edem", tangential_damping=True,
                        adhesion_model="none", work_of_adhesion=None, surface_energy=None,
                        surface_energy_convention=None, jkr_break="displacement", adhesive_distance=0.0,
                        adhesive_force_fraction=0.0, adhesive_stiffness_fraction=0.0, rolling_stiffness=None,
                        tangential_model="mindlin"):
        """Contact parameters of a material pair. Rolling model "yade" (YADE's Mindlin moment law, docs/models.md):
        rolling_stiffness k_r [N m/rad] > 0 (required, and only allowed, with it), rolling_friction = eta (the cap
        eta R_mean |F_n|, eta = 0: no cap), no rolling_damping. Adhesion (docs/models.md):
        - "jkr" / "dmt": give work_of_adhesion w [J/m^2], or surface_energy gamma with
          surface_energy_convention="per_surface" (w = 2 gamma, as EDEM, LAMMPS and YADE's gamma) or
          "work_of_adhesion" (w = gamma); jkr_break "displacement" (default) or "force" (as LAMMPS);
        - "constant" / "linear": adhesive_distance [m] (Rocky semantics: acts while the gap is below it)
          and adhesive_force_fraction (constant: F = fraction x weight) or adhesive_stiffness_fraction
          (linear: k_c = fraction x the Hertz secant stiffness at an overlap of adhesive_distance).
        tangential_model: "mindlin" (default) or "mindlin_rescale" (the stored tangential force scaled by
        a(t)/a(t-dt) as the contact unloads, as LAMMPS mindlin_rescale/force; docs/models.md)."""
        ia, ib = self.material_id(a), self.material_id(b)
        w = f"interaction '{self.material_name(ia)}'-'{self.material_name(ib)}'"
        e = _check_range("restitution", restitution, 0, 1, lo_open=True, where=w)
        mus = _check_range("friction_static", friction_static, 0, 100, where=w)
        mud = mus if friction_dynamic is None else _check_range("friction_dynamic", friction_dynamic, 0, mus, where=w)
        if rolling_model not in models.ROLLING:
            raise ValueError(f"{w}: rolling_model = {rolling_model!r}; allowed: {sorted(models.ROLLING)}")
        mur = _check_range("rolling_friction", rolling_friction, 0, 100, where=w)
        etar = _check_range("rolling_damping", rolling_damping, 0, 1, where=w)
        kr = 0.0
        if rolling_model == "yade":
            if rolling_stiffness is None:
                raise ValueError(f"{w}: rolling_model 'yade' needs rolling_stiffness k_r [N m/rad] > 0")
            kr = _check_range("rolling_stiffness [N m/rad]", rolling_stiffness, 0, None, lo_open=True, where=w)
            if etar:
                raise ValueError(f"{w}: rolling_model 'yade' has no rolling damping (YADE's moment law); "
                                 f"rolling_damping must be 0, got {rolling_damping!r}")
        elif rolling_stiffness is not None:
            raise ValueError(f"{w}: rolling_stiffness belongs to rolling_model 'yade' (got rolling_model "
                             f"{rolling_model!r}; model C derives k_r from the normal stiffness)")
        for family, name in ((models.DAMPING, damping_model), (models.ADHESION, adhesion_model),
                             (models.JKR_BREAK, jkr_break), (models.TANGENTIAL, tangential_model)):
            if name not in family:
                raise ValueError(f"{w}: {family.label} = {name!r}; allowed: {sorted(family)}")
        wadh = 0.0
        if adhesion_model in models.ADHESION.with_parameter("work_of_adhesion"):
            if (work_of_adhesion is None) == (surface_energy is None):
                raise ValueError(f"{w}: adhesion_model {adhesion_model!r} needs exactly one of work_of_adhesion "
                                 f"[J/m^2] or surface_energy (with surface_energy_convention)")
            if work_of_adhesion is not None:
                if surface_energy_convention is not None:
                    raise ValueError(f"{w}: surface_energy_convention applies to surface_energy, not work_of_adhesion")
                wadh = _check_range("work_of_adhesion [J/m^2]", work_of_adhesion, 0, 1e4, lo_open=True, where=w)
            else:
                if surface_energy_convention not in SURFACE_ENERGY_CONVENTIONS:
                    raise ValueError(f"{w}: surface_energy needs surface_energy_convention in "
                                     f"{SURFACE_ENERGY_CONVENTIONS} (EDEM/LAMMPS/YADE use 'per_surface': w = 2 gamma)")
                gamma = _check_range("surface_energy [J/m^2]", surface_energy, 0, 1e4, lo_open=True, where=w)
                wadh = 2.0 * gamma if surface_energy_convention == "per_surface" else gamma
        elif work_of_adhesion is not None or surface_energy is not None:
            raise ValueError(f"{w}: work_of_adhesion/surface_energy need adhesion_model 'jkr' or 'dmt'")
        dist = _check_range("adhesive_distance [m]", adhesive_distance, 0, 1.0, where=w)
        ffrac = _check_range("adhesive_force_fraction", adhesive_force_fraction, 0, 1e3, where=w)
        kfrac = _check_range("adhesive_stiffness_fraction", adhesive_stiffness_fraction, 0, 1e3, where=w)
        if adhesion_model in models.ADHESION.with_parameter("adhesive_distance"):
            if dist <= 0:
                raise ValueError(f"{w}: adhesion_model {adhesion_model!r} needs adhesive_distance > 0 [m]")
            if adhesion_model == "constant" and kfrac:
                raise ValueError(f"{w}: adhesive_stiffness_fraction belongs to the 'linear' model")
            if adhesion_model == "linear" and ffrac:
                raise ValueError(f"{w}: adhesive_force_fraction belongs to the 'constant' model")
        elif dist or ffrac or kfrac:
            raise ValueError(f"{w}: adhesive_distance and fractions need adhesion_model 'constant' or 'linear'")
        if adhesion_model != "none" and damping_model == "edem":
            # the EDEM form's tensile end of contact would add to the adhesive pull: use a clipped mapping
            raise ValueError(f"{w}: adhesion needs damping_model 'exact' or 'yade' (the 'edem' mapping lets damping "
                             f"pull; with adhesion the viscous force may not add tension)")
        spec = _yadeext.PairSpec()
        spec.restitution, spec.friction_static, spec.friction_dynamic = e, mus, mud
        spec.rolling_model, spec.rolling_friction, spec.rolling_damping = rolling_model, mur, etar
        spec.rolling_stiffness = kr
        spec.damping_model, spec.tangential_damping = damping_model, bool(tangential_damping)
        spec.tangential_model = tangential_model
        adh = spec.adhesion
        adh.model, adh.work_of_adhesion, adh.break_control = adhesion_model, wadh, jkr_break
        adh.adhesive_distance, adh.force_fraction, adh.stiffness_fraction = dist, ffrac, kfrac
        self._e.set_pair(ia, ib, spec)
        kw = dict(a=ia, b=ib, restitution=e, friction_static=mus, friction_dynamic=mud, rolling_model=rolling_model,
                  rolling_friction=mur, rolling_damping=etar, damping_model=damping_model,
                  tangential_damping=bool(tangential_damping), adhesion_model=adhesion_model,
                  jkr_break=jkr_break, adhesive_distance=dist, adhesive_force_fraction=ffrac,
                  adhesive_stiffness_fraction=kfrac)
        if adhesion_model in models.ADHESION.with_parameter("work_of_adhesion"):
            kw["work_of_adhesion"] = wadh
        if rolling_model == "yade":
            kw["rolling_stiffness"] = kr
        if tangential_model != "mindlin":  # (the default leaves the log, and so old checkpoints, as they were)
            kw["tangential_model"] = tangential_model
        self._log.append(("set_interaction", kw))

    def damping_factor(self, a, b):
        """The dimensionless damping factor c/sqrt(S m*) the pair uses (see docs/models.md)."""
        return self._e.pair_damping_factor(self.material_id(a), self.material_id(b))

    def interaction_gap(self, a, b, effective_radius):
        """How far beyond contact (m) the pair still interacts, for the given R* (0 without adhesion)."""
        return self._e.pair_interaction_gap(self.material_id(a), self.material_id(b), float(effective_radius))

    def effective_moduli(self, a, b):
        ia, ib = self.material_id(a), self.material_id(b)
        return self._e.pair_effective_modulus(ia, ib), self._e.pair_effective_shear_modulus(ia, ib)

    # ------------------------------------------------------------------ bodies
    def add_spheres(self, centers, radii, material, velocities=None, angular_velocities=None):
        x = _rows("centers", centers)
        n = x.shape[0]
        r = np.asarray(radii, dtype=float).reshape(-1)
        if r.size == 1 and n > 1:
            r = np.full(n, float(r[0]))
        if r.shape != (n,) or not np.all(np.isfinite(r)) or np.any(r <= 0):
            raise ValueError(f"radii must be {n} finite values > 0")
        if isinstance(material, (str, int, np.integer)):
            mats = np.full(n, self.material_id(material), dtype=np.int64)
        else:
            mats = np.array([self.material_id(m) for m in material], dtype=np.int64)
            if mats.shape != (n,):
                raise ValueError(f"material must be one material or {n} of them")
        v = np.zeros((n, 3)) if velocities is None else _rows("velocities", velocities, n)
        w = np.zeros((n, 3)) if angular_velocities is None else _rows("angular_velocities", angular_velocities, n)
        first = self._e.add_spheres(x, np.ascontiguousarray(r), mats, v, w)
        return np.arange(first, first + n)

    def remove_spheres(self, ids):
        """Remove spheres (an outflow sink): the others keep their order and are renumbered; their
        contact histories are kept. Returns the new index of every old sphere (-1: removed). A removed
        sphere takes its kinetic and potential energy out of the energy balance (Engine::remove_spheres)."""
        ids = np.unique(np.asarray(ids, dtype=np.int64).reshape(-1))
        n = self._e.num_spheres()
        if ids.size and (ids[0] < 0 or ids[-1] >= n):
            raise ValueError("sphere ids must be in [0, %d), got %s" % (n, ids[(ids < 0) | (ids >= n)][:5].tolist()))
        return np.asarray(self._e.remove_spheres(np.ascontiguousarray(ids)), dtype=np.int64)

    def add_plane(self, point, normal, material):
        p, nrm = _vec3("plane point", point), _vec3("plane normal", normal)
        if not np.any(nrm):
            raise ValueError("plane normal must be non-zero")
        wid = self._e.add_plane(p, nrm, self.material_id(material))
        self._log.append(("add_plane", dict(point=p.tolist(), normal=nrm.tolist(), material=self.material_id(material))))
        return wid

    def add_mesh(self, vertices, triangles, material):
        v = _rows("mesh vertices", vertices)
        t = np.asarray(triangles)
        if t.ndim != 2 or t.shape[1] != 3 or not np.issubdtype(t.dtype, np.integer):
            raise ValueError(f"mesh triangles must be an integer array of shape (T, 3), got {t.shape} {t.dtype}")
        t = np.ascontiguousarray(t, dtype=np.int64)
        wid = self._e.add_mesh(v, t, self.material_id(material))
        self._mesh_vertices0[wid] = v.copy()  # the unworn reference pose (wear_state's shifts)
        self._log.append(("add_mesh", dict(vertices=v.tolist(), triangles=t.tolist(), material=self.material_id(material))))
        return wid

    def add_stl(self, path, material, scale=1.0, weld_tolerance=None, check=True, **check_options):
        """Load an STL mesh (ASCII or binary, via meshio), weld duplicate vertices and add it as a wall.

        check=True (default) first runs yadeext.mesh_check.check_stl (CGAL: degenerate and duplicate
        faces, non-manifold edges, inconsistent orientation, self-intersections; holes and outward
        orientation only if check_options state what to expect, e.g. expect_closed=True or
        expected_boundary_loops=2) and raises MeshError naming the file and the faces; nothing is
        repaired.  check=False skips it (e.g. for a mesh checked once already)."""
        from yadeext.core.mesh_io import read_stl
        if check:
            from yadeext.core.mesh_check import check_stl
            check_stl(path, scale=scale, weld_tolerance=weld_tolerance, **check_options)
        elif check_options:
            raise ValueError("add_stl: check options %s given with check=False" % sorted(check_options))
        v, t = read_stl(path, scale=scale, weld_tolerance=weld_tolerance)
        return self.add_mesh(v, t, material)

    def set_translation(self, wall, velocity, t_start=0.0, t_stop=math.inf):
        self._e.set_translation(int(wall), _vec3("velocity", velocity), float(t_start), float(t_stop))
        self._log.append(("set_translation", dict(wall=int(wall), velocity=list(map(float, velocity)),
                                                  t_start=float(t_start), t_stop=float(t_stop))))

    def set_rotation(self, wall, center, axis, angular_speed, t_start=0.0, t_stop=math.inf):
        self._e.set_rotation(int(wall), _vec3("center", center), _vec3("axis", axis), float(angular_speed),
                             float(t_start), float(t_stop))
        self._log.append(("set_rotation", dict(wall=int(wall), center=list(map(float, center)),
                                               axis=list(map(float, axis)), angular_speed=float(angular_speed),
                                               t_start=float(t_start), t_stop=float(t_stop))))

    def set_surface_velocity(self, wall, velocity):
        """A conveyor belt: the wall's surface moves along itself at `velocity` [m/s] while the wall stays
        in place; friction drags what lies on it. A plane's velocity must be tangent to it."""
        self._e.set_surface_velocity(int(wall), _vec3("velocity", velocity))
        self._log.append(("set_surface_velocity", dict(wall=int(wall), velocity=list(map(float, velocity)))))

    def set_surface_rotation(self, wall, center, axis, angular_speed):
        """A turning surface of revolution (a head pulley, a roll) that stays in place: its surface moves
        at angular_speed [rad/s] about `axis` through `center` (right-handed), so friction drags what
        touches it, while the mesh does not move. Exact for a mesh that is a body of revolution about that
        axis (its facets then stand for the turning surface; the polygon's corners do not turn and kick,
        as those of set_rotation's turning mesh do) and free of neighbour rebuilds; wall_torque is then
        taken about `center`. Not for a wall with a motion (set_rotation / set_translation)."""
        self._e.set_surface_rotation(int(wall), _vec3("center", center), _vec3("axis", axis), float(angular_speed))
        self._log.append(("set_surface_rotation", dict(wall=int(wall), center=list(map(float, center)),
                                                       axis=list(map(float, axis)), angular_speed=float(angular_speed))))

    def set_drive(self, wall, center, axis, inertia_kg_m2, stall_torque_N_m, no_load_speed_rad_s,
                  initial_speed_rad_s=0.0, stall_speed_fraction=0.05):
        """A torque-limited drive turning the wall about center/axis (instead of an imposed speed): the
        shaft's speed follows I domega/dt = T_motor(omega) + T_load with a linear motor curve
        T_motor = stall_torque (1 - omega / no_load_speed) and the spheres' moment T_load; not
        back-drivable (omega >= 0). Below stall_speed_fraction x no_load_speed it is stalled: the
        stall and recovery events are in drive_events(). Checkpoints carry the drive's state (speed,
        angle, load torque, stall flag, events): a restored run continues bitwise."""
        self._e.set_drive(int(wall), _vec3("center", center), _vec3("axis", axis), float(inertia_kg_m2),
                          float(stall_torque_N_m), float(no_load_speed_rad_s), float(initial_speed_rad_s),
                          float(stall_speed_fraction))
        self._log.append(("set_drive", dict(wall=int(wall), center=list(map(float, center)), axis=list(map(float, axis)),
                                            inertia_kg_m2=float(inertia_kg_m2), stall_torque_N_m=float(stall_torque_N_m),
                                            no_load_speed_rad_s=float(no_load_speed_rad_s),
                                            initial_speed_rad_s=float(initial_speed_rad_s),
                                            stall_speed_fraction=float(stall_speed_fraction))))

    WEAR_FORMS = {"off": 0, "edem": 1, "rocky": 2}

    def set_wear_update(self, wall, form, k_over_h_per_Pa=None, c_m3_per_J=None, interval_steps=100):
        """Archard wear with geometry update on a mesh wall (off by default): the wear volume of each
        triangle accrues per step from its contacts, in EDEM's form dV = (K/H) F_n ds
        (form="edem", k_over_h_per_Pa = K/H: K dimensionless, H the liner's hardness [Pa]) or Rocky's
        dV = C dW_t (form="rocky", c_m3_per_J = C [m^3/J], W_t the shear work); every interval_steps
        steps (counted from step 0) each vertex of the mesh moves against the normals of its triangles
        by their pending volume over their area (a triangle whose vertices are its own sinks by V/A; a
        flat patch loses exactly the volume). form="off" stops it (the pending wear is applied first,
        the worn shape kept). wear_state(wall) gives the volumes, depths and vertex shifts."""
        where = "set_wear_update"
        f = Fields(where, arguments=True)
        form = f.choice("form", form, tuple(self.WEAR_FORMS))
        w = int(wall)
        if not 0 <= w < self.num_walls:
            raise ValueError("%s: wall must be in [0, %d), got %r" % (where, self.num_walls, wall))
        if self._e.wall_is_plane(w) and form != "off":
            raise ValueError("%s: wall %d is a plane; the wear geometry update needs a mesh wall" % (where, w))
        need, other = {"edem": ("k_over_h_per_Pa", "c_m3_per_J"), "rocky": ("c_m3_per_J", "k_over_h_per_Pa"),
                       "off": (None, None)}[form]
        given = {"k_over_h_per_Pa": k_over_h_per_Pa, "c_m3_per_J": c_m3_per_J}
        if other is not None and given[other] is not None:
            raise ValueError("%s: form=%r takes %s, not %s" % (where, form, need, other))
        if form == "off" and (k_over_h_per_Pa is not None or c_m3_per_J is not None):
            raise ValueError("%s: form='off' takes no coefficient" % where)
        coef = 0.0 if need is None else f.number(need, given[need], 0, 1.0, lo_open=True)
        n = 1 if form == "off" else f.integer("interval_steps", interval_steps, 1, None)
        self._e.set_wear(w, self.WEAR_FORMS[form], coef, n)
        kw = dict(wall=w, form=form, interval_steps=int(n))
        if need is not None:
            kw[need] = coef
        self._log.append(("set_wear_update", kw))

    def wear_state(self, wall):
        """The wear geometry update of a mesh wall: form, interval_steps, per triangle volume_m3 (worn
        since set_wear_update, moved into the shape or pending), pending_m3 (signed, not yet moved),
        area_m2 and depth_m = volume / area; per vertex shift_m (the vertex's displacement by wear, in
        the wall's reference pose) and normal_shift_m (its length)."""
        w = int(wall)
        if not 0 <= w < self.num_walls or self._e.wall_is_plane(w):
            raise ValueError("wear_state: wall %r is not a mesh wall of this scene" % (wall,))
        d = dict(self._e.wear_state(w))
        inv = {v: k for k, v in self.WEAR_FORMS.items()}
        d["form"] = inv[int(d.pop("form"))]
        d.pop("coefficient")
        v0 = np.asarray(d.pop("reference_vertices"))
        t = np.asarray(self._e.wall_triangles(w))
        area = 0.5 * np.linalg.norm(np.cross(v0[t[:, 1]] - v0[t[:, 0]], v0[t[:, 2]] - v0[t[:, 0]]), axis=1)
        d["volume_m3"], d["pending_m3"] = np.asarray(d["volume_m3"]), np.asarray(d["pending_m3"])
        d["area_m2"] = area
        d["depth_m"] = d["volume_m3"] / area if len(d["volume_m3"]) else np.zeros_like(area)
        d["shift_m"] = v0 - self._mesh_vertices0[w]
        d["normal_shift_m"] = np.linalg.norm(d["shift_m"], axis=1)
        return d

    def drive_state(self, wall):
        """{omega [rad/s], angle [rad], load_torque [N m] (the spheres' moment about the axis at the last
        step), motor_torque [N m], stalled} of a driven wall."""
        return dict(self._e.drive_state(int(wall)))

    def set_wall_loads(self, on=True):
        """Start (zeroed) or stop the per-triangle load accumulation on every wall (wall_loads)."""
        self._e.set_wall_loads(bool(on))

    def wall_loads(self, wall):
        """Per-triangle load integrals of a wall since set_wall_loads(True) (a plane: one entry):
        normal_impulse_N_s, shear_impulse_N_s, normal_sliding_N_m (F_n x sliding distance: Archard's
        Q = (K/H) x this, EDEM's form), shear_work_J (Rocky's form: dV = C x this), impact_energy_J
        (1/2 m v_n^2 of each contact begun), impacts, time_s; and, for a mesh, area_m2 and the mean
        normal_pressure_Pa and shear_stress_Pa over time_s."""
        d = {k: (np.asarray(v) if not isinstance(v, float) else v) for k, v in dict(self._e.wall_loads(int(wall))).items()}
        if self._e.wall_is_plane(int(wall)):
            return d
        v, t = np.asarray(self._e.wall_vertices(int(wall))), np.asarray(self._e.wall_triangles(int(wall)))
        area = 0.5 * np.linalg.norm(np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]]), axis=1)
        d["area_m2"] = area
        T = d["time_s"]
        d["normal_pressure_Pa"] = d["normal_impulse_N_s"] / (area * T) if T > 0 else np.zeros_like(area)
        d["shear_stress_Pa"] = d["shear_impulse_N_s"] / (area * T) if T > 0 else np.zeros_like(area)
        return d

    def wall_cell_data(self):
        """Per wall, the accumulated loads as VTK cell data (vtk.write_step writes them with the walls):
        {normal_pressure_Pa, shear_stress_Pa, impact_energy_J, impacts, normal_sliding_N_m, shear_work_J}
        per triangle for a mesh once set_wall_loads(True) has accumulated time, and {wear_depth_m,
        wear_volume_m3} for a mesh with wear books (set_wear_update); None for planes (no triangles of
        their own) and for a mesh with neither."""
        out = []
        for w in range(self.num_walls):
            if self._e.wall_is_plane(w):
                out.append(None)
                continue
            d = {}
            if self._e.wall_loads(w)["time_s"] > 0.0:
                L = self.wall_loads(w)
                d.update({k: L[k] for k in ("normal_pressure_Pa", "shear_stress_Pa", "impact_energy_J", "impacts",
                                            "normal_sliding_N_m", "shear_work_J")})
            if len(self._e.wear_state(w)["volume_m3"]):
                W = self.wear_state(w)
                d.update(wear_depth_m=W["depth_m"], wear_volume_m3=W["volume_m3"])
            out.append(d or None)
        return out

    def drive_events(self):
        """Stall and recovery events of every drive: [{wall, time, kind, omega, load_torque}]."""
        return [dict(d) for d in self._e.drive_events()]

    def set_oscillation(self, wall, amplitude, frequency_hz, phase=0.0, t_start=0.0, t_stop=math.inf):
        _check_range("frequency_hz", frequency_hz, 0, None, lo_open=True, where="set_oscillation")
        self._e.set_oscillation(int(wall), _vec3("amplitude", amplitude), float(frequency_hz), float(phase),
                                float(t_start), float(t_stop))
        self._log.append(("set_oscillation", dict(wall=int(wall), amplitude=list(map(float, amplitude)),
                                                  frequency_hz=float(frequency_hz), phase=float(phase),
                                                  t_start=float(t_start), t_stop=float(t_stop))))

    def block_dofs(self, ids, dofs):
        """Block degrees of freedom, YADE style: 'x','y','z' translations, 'X','Y','Z' rotations.
        A blocked DOF keeps the velocity it has (set it first to prescribe a motion)."""
        mask = 0
        for c in dofs:
            if c not in _DOF_BITS:
                raise ValueError(f"block_dofs: unknown DOF {c!r}; allowed: x y z X Y Z")
            mask |= _DOF_BITS[c]
        ids = np.atleast_1d(np.asarray(ids, dtype=np.int64))
        if ids.size and (ids.min() < 0 or ids.max() >= self.num_spheres):
            raise ValueError(f"block_dofs: sphere ids must be in [0, {self.num_spheres})")
        self._e.set_blocked(ids, mask)

    # ------------------------------------------------------------------ parameters
    num_spheres = property(lambda self: self._e.num_spheres())
    num_walls = property(lambda self: self._e.num_walls())
    time = property(lambda self: self._e.time)
    steps = property(lambda self: self._e.steps_done)
    neighbour_builds = property(lambda self: self._e.neighbour_builds)

    @property
    def gravity(self):
        return self._e.gravity

    @gravity.setter
    def gravity(self, g):
        g = _vec3("gravity", g)
        self._e.gravity = g
        self._log.append(("gravity", {"gravity": g.tolist()}))

    # engine settings passed through, each range-checked on set (ValueError naming it and its range)
    dt = _engine_number("dt", "dt [s]", 0, None, lo_open=True)

    @property
    def threads(self):
        return self._e.threads

    @threads.setter
    def threads(self, n):
        self._e.threads = Fields("", arguments=True).integer("threads", n, 1, 1024)

    skin = _engine_number("skin", "skin [m]", 0, None)

    @property
    def integrator(self):
        return models.INTEGRATOR.name(self._e.integrator)

    @integrator.setter
    def integrator(self, name):
        if name not in models.INTEGRATOR:
            raise ValueError(f"integrator = {name!r}; allowed: {sorted(models.INTEGRATOR)}")
        self._e.integrator = models.INTEGRATOR.value(name)

    max_overlap_fraction = _engine_number("max_overlap_fraction", "max_overlap_fraction", 0, 1, lo_open=True)
    energy_runaway_factor = _engine_number("energy_runaway_factor", "energy_runaway_factor", 1, None)
    wall_radius_factor = _engine_number("wall_radius_factor", "wall_radius_factor", 0, 10, lo_open=True)

    @property
    def wall_contact_per_triangle(self):
        """True: one contact per triangle within reach, as YADE's facets (a verification switch; docs/models.md)."""
        return bool(self._e.wall_contact_per_triangle)

    @wall_contact_per_triangle.setter
    def wall_contact_per_triangle(self, v):
        if not isinstance(v, (bool, np.bool_)):
            raise TypeError("wall_contact_per_triangle must be True or False, got %r" % (v,))
        self._e.wall_contact_per_triangle = bool(v)

    def rayleigh_time(self):
        return self._e.rayleigh_time()

    def rayleigh_time_step(self, safety=0.2):
        """dt = safety x the smallest Rayleigh time (safety in (0, 1]; EDEM and Rocky advise 0.1-0.4)."""
        s = _check_range("safety", safety, 0, 1, lo_open=True, where="rayleigh_time_step")
        if self.num_spheres == 0:
            raise ValueError("rayleigh_time_step: add spheres first")
        return s * self._e.rayleigh_time()

    # ------------------------------------------------------------------ running
    def run(self, duration=None, steps=None, progress=False, callback=None, callback_every_s=None):
        """Advance by `duration` seconds or by `steps` steps. `progress=True` prints a periodic line
        with ETA; `callback(scene)` is called every `callback_every_s` of simulated time."""
        if (duration is None) == (steps is None):
            raise ValueError("run: give exactly one of duration [s] or steps")
        if self.dt <= 0:
            raise ValueError("run: set scene.dt first (e.g. scene.dt = scene.rayleigh_time_step(0.2))")
        if steps is None:
            _check_range("duration [s]", duration, 0, None, where="run")
            steps = int(round(duration / self.dt))
        steps = int(steps)
        if steps < 0:
            raise ValueError("run: steps must be >= 0")
        bar = ProgressLine(steps * self.dt, particles=self.num_spheres) if progress else None
        cb_steps = max(1, int(round(callback_every_s / self.dt))) if callback_every_s else None
        done = 0
        chunk = 64
        while done < steps:
            n = min(chunk, steps - done)
            if cb_steps:
                n = min(n, cb_steps - (self.steps % cb_steps))
            t0 = _time.perf_counter()
            self._e.step(n)
            elapsed = _time.perf_counter() - t0
            done += n
            # aim at ~0.2 s chunks so the progress line and Ctrl-C stay responsive
            chunk = int(min(max(chunk * (0.2 / elapsed if elapsed > 0 else 2.0), 16), 1 << 20))
            if bar:
                bar.update(done * self.dt, done)
            if cb_steps and self.steps % cb_steps == 0 and callback:
                callback(self)
        if bar:
            bar.update(done * self.dt, done, force=True)
        return self

    def run_until_kinetic_energy(self, threshold_J, max_duration, check_every_s=None, progress=False):
        """Run until the translational+rotational kinetic energy falls below threshold_J (returns True),
        or until max_duration has passed (returns False)."""
        _check_range("threshold_J", threshold_J, 0, None, where="run_until_kinetic_energy")
        _check_range("max_duration [s]", max_duration, 0, None, lo_open=True, where="run_until_kinetic_energy")
        check = check_every_s or max(50 * self.dt, max_duration / 200.0)
        t_end = self.time + max_duration
        bar = ProgressLine(max_duration, label="settle", particles=self.num_spheres) if progress else None
        t_start, steps_start = self.time, self.steps
        while self.time < t_end - 0.5 * self.dt:
            self.run(duration=min(check, t_end - self.time))
            if bar:
                bar.update(self.time - t_start, self.steps - steps_start)
            if self.energy()["kinetic"] < threshold_J:
                return True
        return False

    # ------------------------------------------------------------------ state
    positions = property(lambda self: self._e.positions())
    velocities = property(lambda self: self._e.velocities())
    angular_velocities = property(lambda self: self._e.angular_velocities())
    orientations = property(lambda self: self._e.orientations())
    radii = property(lambda self: self._e.radii())
    masses = property(lambda self: self._e.masses())
    material_ids = property(lambda self: self._e.materials())
    forces = property(lambda self: self._e.forces())
    torques = property(lambda self: self._e.torques())

    def set_positions(self, x):
        self._e.set_positions(_rows("positions", x, self.num_spheres))

    def set_velocities(self, v):
        self._e.set_velocities(_rows("velocities", v, self.num_spheres))

    def set_angular_velocities(self, w):
        self._e.set_angular_velocities(_rows("angular_velocities", w, self.num_spheres))

    def energy(self):
        return dict(self._e.energy())

    def contacts(self):
        return {k: v for k, v in self._e.contacts().items()}

    def wall_force(self, wall):
        return self._e.wall_force(int(wall))

    def wall_torque(self, wall):
        return self._e.wall_torque(int(wall))

    def wall_impulse(self, wall):
        """The integrals over every step since the scene began of the wall's resultant force and torque
        (wall_force, wall_torque): {"force_N_s": (3,), "torque_N_m_s": (3,)}. The time mean over a window is
        the difference of two readings over its length, however seldom it is read (carried by checkpoints)."""
        f, t = self._e.wall_impulse(int(wall))
        return {"force_N_s": np.asarray(f), "torque_N_m_s": np.asarray(t)}

    def wall_meshes(self, plane_half_size=None):
        """Current wall geometry as a list of (vertices, triangles); planes as a square of
        2 * plane_half_size (default: the spheres' extent)."""
        from yadeext.core.vtk import plane_quad
        if plane_half_size is None:
            pos = self.positions
            plane_half_size = float(np.ptp(pos, axis=0).max()) if len(pos) else 1.0
            plane_half_size = max(plane_half_size, 10 * float(self.radii.max()) if len(pos) else 1.0)
        out = []
        for w in range(self.num_walls):
            if self._e.wall_is_plane(w):
                out.append(plane_quad(self._e.wall_plane_point(w), self._e.wall_plane_normal(w), plane_half_size))
            else:
                out.append((self._e.wall_vertices(w), self._e.wall_triangles(w)))
        return out

    # ------------------------------------------------------------------ checkpoints
    def save_checkpoint(self, path):
        """Write the whole state (set-up, spheres, contact histories, energy books) to an .npz, atomically."""
        c = self.contacts()
        arrays = dict(
            log=np.frombuffer(json.dumps(self._log).encode(), dtype=np.uint8),
            positions=self.positions, velocities=self.velocities, angular_velocities=self.angular_velocities,
            orientations=self.orientations, radii=self.radii, material_ids=self.material_ids,
            blocked=self._e.blocked_masks(),
            scalars=np.array([self.time, self.steps, self.dt, self.skin, self._e.threads, self._e.integrator,
                              self.max_overlap_fraction, self.energy_runaway_factor, self.wall_radius_factor,
                              float(self._e.forces_valid())]),
            forces=self.forces, torques=self.torques,
            energy=np.frombuffer(json.dumps(self.energy()).encode(), dtype=np.uint8),
            contact_i=c["i"], contact_j=c["j"], contact_normal=c["normal"], contact_ft=c["tangential_force"],
            contact_mr=c["rolling_torque"], contact_flags=c["flags"], contact_jkr_root=c["jkr_root"],
            contact_kt_prev=c["tangential_stiffness_prev"],
            # the last neighbour build: replayed on load, so that the restored run splits and renews its
            # neighbour lists exactly as the uninterrupted one (bitwise continuation)
            build_time=np.array([self._e.build_time()]), build_positions=self._e.build_positions(),
            wall_contact_per_triangle=np.array([self.wall_contact_per_triangle]))
        arrays.update(self._wall_checkpoint_arrays())
        # the last evaluation's outputs in the wall slots (rows of c's wall contacts, in order): velocity
        # Verlet books the wall loads and the wear of its first step from them
        arrays.update({"wall_slot_" + k: np.asarray(v) for k, v in self._e.wall_slot_outputs().items()})

        with atomic_path(path) as tmp:
            with open(tmp, "wb") as f:
                np.savez(f, **arrays)

    def _wall_checkpoint_arrays(self):
        """The walls' run state: per wall the resultant of the last step and its integrals, the build state (drive angle at
        the last neighbour build, wear shift since), a drive's shaft state; the drive events; the load
        accumulation; a worn mesh's reference pose and wear books."""
        walls = []
        arrays = {}
        for w in range(self.num_walls):
            angle_at_build, wear_shift = self._e.wall_build_state(w)
            imp = self.wall_impulse(w)
            rec = dict(force=np.asarray(self.wall_force(w)).tolist(), torque=np.asarray(self.wall_torque(w)).tolist(),
                       force_impulse=imp["force_N_s"].tolist(), torque_impulse=imp["torque_N_m_s"].tolist(),
                       angle_at_build=float(angle_at_build), wear_shift_since_build=float(wear_shift))
            try:
                st = self._e.drive_state(w)
                rec["drive"] = dict(omega=float(st["omega"]), angle=float(st["angle"]),
                                    load_torque=float(st["load_torque"]), stalled=bool(st["stalled"]))
            except ValueError:  # no drive on this wall
                pass
            L = dict(self._e.wall_loads(w))
            if len(L["normal_impulse_N_s"]):
                arrays["wall_loads_%d" % w] = np.vstack([np.asarray(L[k], dtype=float) for k in _LOAD_KEYS])
            ws = dict(self._e.wear_state(w)) if not self._e.wall_is_plane(w) else None
            if ws is not None and len(ws["volume_m3"]):
                arrays["wear_vertices_%d" % w] = np.asarray(ws["reference_vertices"])
                arrays["wear_volume_%d" % w] = np.asarray(ws["volume_m3"])
                arrays["wear_pending_%d" % w] = np.asarray(ws["pending_m3"])
            walls.append(rec)
        ev = self.drive_events()
        state = dict(walls=walls, wall_loads_on=bool(self._e.wall_loads_on()),
                     wall_loads_time_s=float(self._e.wall_loads(0)["time_s"]) if self.num_walls else 0.0,
                     drive_events=[[int(e["wall"]), float(e["time"]), e["kind"] == "stall", float(e["omega"]),
                                    float(e["load_torque"])] for e in ev])
        arrays["walls_state"] = np.frombuffer(json.dumps(state).encode(), dtype=np.uint8)
        return arrays

    def _restore_walls(self, path, z, replayed_build):
        """Put the walls' run state of a checkpoint back (_wall_checkpoint_arrays). A checkpoint written
        before it was saved (no walls_state) loads when its scene has no drive and no wear update (there is
        nothing to restore but the wall loads, which such files never carried); with a drive or wear it is
        refused: the shaft's speed and stall flag (or the worn shape) are not in the file, and starting the
        drive again at its initial speed would silently give another run."""
        stateful = sorted({kw["wall"] for name, kw in self._log if name in ("set_drive", "set_wear_update")})
        if "walls_state" not in z.files:
            if stateful:
                raise ValueError(
                    "%s: checkpoint has no wall state (written before drive and wear state were saved) but its "
                    "scene has a torque-limited drive or a wear update on wall(s) %s: the shaft speed, angle, "
                    "stall flag and events (or the worn shape) cannot be restored; restart the run from its "
                    "beginning" % (path, stateful))
            return
        st = json.loads(bytes(z["walls_state"]).decode())
        if len(st["walls"]) != self.num_walls:
            raise ValueError("%s: walls_state has %d walls, the scene %d" % (path, len(st["walls"]), self.num_walls))
        for w, rec in enumerate(st["walls"]):
            self._e.restore_wall_resultant(w, np.asarray(rec["force"], dtype=float), np.asarray(rec["torque"], dtype=float))
            if "force_impulse" in rec:   # files written before the impulses were saved: counted from the restore
                self._e.restore_wall_impulse(w, np.asarray(rec["force_impulse"], dtype=float),
                                             np.asarray(rec["torque_impulse"], dtype=float))
            if "drive" in rec:
                d = rec["drive"]
                self._e.restore_drive(w, d["omega"], d["angle"], d["load_torque"], d["stalled"])
            elif w in stateful and any(n == "set_drive" and kw["wall"] == w for n, kw in self._log):
                raise ValueError("%s: walls_state of wall %d has no drive state" % (path, w))
            if replayed_build:
                self._e.restore_wall_build_state(w, rec["angle_at_build"], rec["wear_shift_since_build"])
            key = "wall_loads_%d" % w
            if key in z.files:
                self._e.restore_triangle_loads(w, *[np.ascontiguousarray(r) for r in z[key]])
            if "wear_vertices_%d" % w in z.files:
                self._e.restore_wear(w, np.ascontiguousarray(z["wear_vertices_%d" % w]),
                                     np.ascontiguousarray(z["wear_volume_%d" % w]),
                                     np.ascontiguousarray(z["wear_pending_%d" % w]))
            elif any(n == "set_wear_update" and kw["wall"] == w and kw["form"] != "off" for n, kw in self._log):
                raise ValueError("%s: wall %d has a wear update but the checkpoint has no wear_vertices_%d" % (path, w, w))
        self._e.restore_wall_loads(bool(st["wall_loads_on"]), float(st["wall_loads_time_s"]))
        ev = np.asarray(st["drive_events"], dtype=float).reshape(-1, 5)
        self._e.set_drive_events(np.ascontiguousarray(ev[:, 0], dtype=np.int64), *[np.ascontiguousarray(ev[:, k])
                                                                                    for k in range(1, 5)])

    @classmethod
    def load_checkpoint(cls, path):
        with np.load(path) as z:
            log = json.loads(bytes(z["log"]).decode())
            scene = cls(gravity=log[0][1]["gravity"])
            for name, kw in log[1:]:
                if name == "gravity":
                    scene.gravity = kw["gravity"]
                else:
                    getattr(scene, name)(**kw)
            ids = np.arange(len(z["radii"]))
            if len(ids):
                scene._e.add_spheres(np.ascontiguousarray(z["positions"]), np.ascontiguousarray(z["radii"]),
                                     np.ascontiguousarray(z["material_ids"], dtype=np.int64),
                                     np.ascontiguousarray(z["velocities"]), np.ascontiguousarray(z["angular_velocities"]))
                scene._e.set_orientations(np.ascontiguousarray(z["orientations"]))
                for mask in np.unique(z["blocked"]):
                    if mask:
                        scene._e.set_blocked(ids[z["blocked"] == mask].astype(np.int64), int(mask))
            t, steps, dt, skin, threads, integ, mof, erf, wrf, forces_valid = z["scalars"]
            scene._e.dt = float(dt)
            scene._e.skin = float(skin)
            scene._e.threads = int(threads)
            scene._e.integrator = int(integ)
            scene._e.max_overlap_fraction = float(mof)
            scene._e.energy_runaway_factor = float(erf)
            scene._e.wall_radius_factor = float(wrf)
            scene._e.wall_contact_per_triangle = "wall_contact_per_triangle" in z.files and bool(z["wall_contact_per_triangle"][0])
            scene._e.time = float(t)
            scene._e.steps_done = int(steps)
            rows = [np.ascontiguousarray(z["contact_i"], dtype=np.int64),
                    np.ascontiguousarray(z["contact_j"], dtype=np.int64),
                    np.ascontiguousarray(z["contact_normal"]), np.ascontiguousarray(z["contact_ft"]),
                    np.ascontiguousarray(z["contact_mr"]), np.ascontiguousarray(z["contact_flags"], dtype=np.int64),
                    np.ascontiguousarray(z["contact_jkr_root"] if "contact_jkr_root" in z.files
                                         else np.zeros(len(z["contact_i"])), dtype=np.float64),
                    # older files have no mindlin_rescale history: they predate the option, so it was 0
                    np.ascontiguousarray(z["contact_kt_prev"] if "contact_kt_prev" in z.files
                                         else np.zeros(len(z["contact_i"])), dtype=np.float64)]
            walls = rows[1] < 0
            if "wall_slot_triangle" in z.files and len(z["wall_slot_triangle"]) == int(walls.sum()):
                # pairs first, then the wall slots with the outputs of the last evaluation (the order of
                # contacts(): pairs, then walls, so the histories queue as before)
                scene._e.restore_contacts(*[np.ascontiguousarray(r[~walls]) for r in rows])
                scene._e.restore_wall_slots(*[np.ascontiguousarray(r[walls]) for r in rows],
                                            *[np.ascontiguousarray(z["wall_slot_" + k], dtype=np.int64)
                                              for k in ("triangle", "fresh")],
                                            np.ascontiguousarray(z["wall_slot_point"]),
                                            *[np.ascontiguousarray(z["wall_slot_" + k]) for k in ("overlap", "normal_force")],
                                            np.ascontiguousarray(z["wall_slot_force"]),
                                            np.ascontiguousarray(z["wall_slot_torque"]))
            else:
                scene._e.restore_contacts(*rows)
            replayed = "build_positions" in z.files and len(z["build_positions"]) == len(ids) and len(ids) > 0
            if replayed:
                scene._e.restore_build_state(float(z["build_time"][0]), np.ascontiguousarray(z["build_positions"]))
            # (before restore_forces: a restored worn shape marks the forces stale)
            scene._restore_walls(path, z, replayed)
            if len(ids):
                # velocity Verlet starts a step by kicking with the forces of the last evaluation
                scene._e.restore_forces(np.ascontiguousarray(z["forces"]), np.ascontiguousarray(z["torques"]),
                                        bool(forces_valid))
            if int(steps) > 0:
                scene._e.set_energy_state(json.loads(bytes(z["energy"]).decode()))
        return scene
