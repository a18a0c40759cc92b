"""Equipment studies: one study file (TOML) -> one reproducible folder (``yadeext study``).

    study = load_study("studies/equipment/transfer_chute/study.toml", quick=False)
    summary = run_study(study, out_dir, engine="native", progress=True, workers=1)

A study file names the equipment kind (EQUIPMENT below), its geometry overrides, the feed (mass rate,
components by mass fraction with their size distributions), the contact parameters (pair cards plus
explicit, sourced assumptions where the cards have none), the run, the blockage rule and, optionally, a
sweep and a redesign. The nominal point runs with every output (time series CSV, VTK of spheres and walls
with the per-triangle loads, PNG plots); the sweep points (levels x feed realisations, for the nominal
geometry and the redesign) write their summary each; a point whose summary.json holds the same point_key
(its inputs, the engine, the code) is not run again, so a killed study resumes. Format: docs/equipment.md, "Study files".
"""
import copy
import itertools
import json
import os
import sys
import time

from yadeext.core import vtk as vtk_mod
from yadeext.equipment import blockage as blockage_mod
from yadeext.equipment import roller_screen, transfer_chute
from yadeext.equipment.flow import run_flow
from yadeext.equipment import scene_setup
from yadeext.equipment.scene_setup import StudyError
from yadeext.lab import materials as mat_mod
from yadeext.lab import psd as psd_mod
from yadeext.util import Fields, ProgressLine, plain, read_toml, write_json_atomic, write_rows_csv, write_text_atomic

__all__ = ["EQUIPMENT", "StudyError", "load_study", "run_study", "run_point", "sweep_points", "rebuild_report"]

G = 9.81


# kind -> module with parameters(overrides, where), build_device(study), OUTPUT_KEYS, headline(nominal), sweep_table,
# sweep_summary, sweep_plots and report (one entry per kind)
EQUIPMENT = {"transfer_chute": transfer_chute, "roller_screen": roller_screen}

_TOP = {"study", "geometry", "feed", "interactions", "run", "blockage", "sweep", "redesign", "quick"}
_RUN_DEFAULTS = {"duration_s": 4.0, "chunk_s": 0.005, "time_step_safety": 0.2, "damping_stability_margin": 0.7,
                 "damping_reference_overlap": 0.05, "threads": 1, "vtk_every_s": 0.5, "max_overlap_fraction": 0.2}
_ADHESION_KEYS = {"model", "surface_energy_J_m2", "surface_energy_convention", "apply_to", "source"}


def _deep_update(base, over):
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(base.get(k), dict):
            _deep_update(base[k], v)
        else:
            base[k] = copy.deepcopy(v)
    return base


def load_study(path, quick=False, card_folders=()):
    """Read and check a study file; with quick, its [quick] tables override the others. card_folders
    (``--materials DIR``): folders searched for cards before YADEEXT_MATERIALS_DIR and materials/;
    made absolute and carried in the study dict (``card_folders``), so a sweep's worker processes,
    which get the dict, find the same cards."""
    raw = read_toml(path, "study file", StudyError)
    f = Fields(path, StudyError)
    folders = [os.path.abspath(os.fspath(d)) for d in card_folders]
    for d in folders:
        if not os.path.isdir(d):
            raise StudyError("--materials %s: not a folder (a folder of cards: <name>.toml, pairs/<a>__<b>.toml)" % d)
    unknown = sorted(set(raw) - _TOP)
    if unknown:
        f.fail(unknown[0], "unknown table (allowed: %s)" % sorted(_TOP))
    if quick:
        _deep_update(raw, raw.get("quick", {}))
    st = raw.get("study", {})
    for k in ("name", "kind"):
        if not isinstance(st.get(k), str) or not st.get(k):
            f.fail("study." + k, "required (a string)")
    kind = f.choice("study.kind", st["kind"], list(EQUIPMENT))
    mod = EQUIPMENT[kind]
    try:
        geometry = mod.parameters(raw.get("geometry", {}), where="%s: geometry" % path)
    except ValueError as e:
        raise StudyError(str(e)) from None
    feed = _check_feed(f, raw.get("feed", {}), path)
    inter = _check_interactions(f, raw.get("interactions", {}))
    run = dict(_RUN_DEFAULTS)
    for k, v in raw.get("run", {}).items():
        if k not in _RUN_DEFAULTS:
            f.fail("run." + k, "unknown field (allowed: %s)" % sorted(_RUN_DEFAULTS))
        run[k] = v
    run["duration_s"] = f.number("run.duration_s", run["duration_s"], 0.0, 1e4, lo_open=True)
    run["chunk_s"] = f.number("run.chunk_s", run["chunk_s"], 0.0, run["duration_s"], lo_open=True)
    run["time_step_safety"] = f.number("run.time_step_safety", run["time_step_safety"], 0.0, 0.5, lo_open=True)
    run["damping_stability_margin"] = f.number("run.damping_stability_margin", run["damping_stability_margin"],
                                               0.0, 1.0, lo_open=True)
    run["damping_reference_overlap"] = f.number("run.damping_reference_overlap", run["damping_reference_overlap"],
                                                0.0, 0.5, lo_open=True)
    run["threads"] = f.integer("run.threads", run["threads"], 1, 1024)
    run["vtk_every_s"] = f.number("run.vtk_every_s", run["vtk_every_s"], 0.0, 1e4)
    run["max_overlap_fraction"] = f.number("run.max_overlap_fraction", run["max_overlap_fraction"], 0.0, 1.0,
                                           lo_open=True)
    try:
        rule = blockage_mod.BlockageRule.from_table(raw.get("blockage", {}), where="%s: blockage" % path)
    except ValueError as e:
        raise StudyError(str(e)) from None
    sweep = _check_sweep(f, raw.get("sweep"), feed) if raw.get("sweep") else None
    redesign = None
    if raw.get("redesign"):
        rd = raw["redesign"]
        for k in ("change", "expected"):
            if not isinstance(rd.get(k), str) or not rd[k].strip():
                f.fail("redesign." + k, "required: say what changes and the expected direction before it is run")
        extra = sorted(set(rd) - {"change", "expected", "geometry"})
        if extra:
            f.fail("redesign." + extra[0], "unknown field (allowed: change, expected, geometry)")
        try:
            rgeom = mod.parameters(dict(raw.get("geometry", {}), **rd.get("geometry", {})),
                                   where="%s: redesign.geometry" % path)
        except ValueError as e:
            raise StudyError(str(e)) from None
        redesign = {"change": rd["change"].strip(), "expected": rd["expected"].strip(), "geometry": rgeom,
                    "overrides": dict(rd.get("geometry", {}))}
    return {"path": os.path.abspath(path), "name": st["name"], "kind": kind,
            "card_folders": list(dict.fromkeys(os.path.normpath(d) for d in folders)),
            "description": str(st.get("description", "")).strip(), "quick": bool(quick),
            "geometry": geometry, "geometry_overrides": dict(raw.get("geometry", {})), "feed": feed,
            "interactions": inter, "run": run, "blockage": rule, "sweep": sweep, "redesign": redesign}


def _check_feed(f, feed, path):
    allowed = {"mass_rate_kg_s", "liner", "fines", "fines_diameter_m", "size_scale", "seed", "components"}
    for k in feed:
        if k not in allowed:
            f.fail("feed." + k, "unknown field (allowed: %s)" % sorted(allowed))
    out = {"mass_rate_kg_s": f.number("feed.mass_rate_kg_s", feed.get("mass_rate_kg_s"), 0.0, 1e5, lo_open=True),
           "liner": feed.get("liner", "steel"), "fines": feed.get("fines", "lump"),
           "fines_diameter_m": feed.get("fines_diameter_m"),
           "size_scale": f.number("feed.size_scale", feed.get("size_scale", 1.0), 0.05, 10.0),
           "seed": f.integer("feed.seed", feed.get("seed", 1), 0, 2 ** 31 - 1)}
    if out["fines"] not in [p.value for p in psd_mod.FinesPolicy]:
        f.fail("feed.fines", "= %r; allowed: %s" % (out["fines"], [p.value for p in psd_mod.FinesPolicy]))
    comps = feed.get("components")
    if not isinstance(comps, list) or not comps:
        f.fail("feed.components", "required: a list of {material, mass_fraction[, psd_card]} tables")
    cs = []
    for i, c in enumerate(comps):
        w = "feed.components[%d]" % i
        extra = sorted(set(c) - {"material", "mass_fraction", "psd_card"})
        if extra:
            f.fail(w + "." + extra[0], "unknown field (allowed: material, mass_fraction, psd_card)")
        if not isinstance(c.get("material"), str):
            f.fail(w + ".material", "required: a material card's name")
        cs.append({"material": c["material"], "psd_card": c.get("psd_card", c["material"]),
                   "mass_fraction": f.number(w + ".mass_fraction", c.get("mass_fraction"), 0.0, 1.0, lo_open=True)})
    total = sum(c["mass_fraction"] for c in cs)
    if abs(total - 1.0) > 1e-9:
        f.fail("feed.components", "the mass fractions must sum to 1, got %.6g" % total)
    out["components"] = cs
    return out


def _check_interactions(f, t):
    allowed = {"set", "dynamic_column_as", "defaults", "pairs", "adhesion"}
    for k in t:
        if k not in allowed:
            f.fail("interactions." + k, "unknown field (allowed: %s)" % sorted(allowed))
    # dynamic_column_as: the reading of the seed's "Dynamic Friction" column (conflict 1), required
    # where a pair's set is a seed set and refused where every set is generic (scene_setup checks it
    # against the cards, which only it loads)
    out = {"set": t.get("set", "table6"), "dynamic_column_as": t.get("dynamic_column_as"),
           "defaults": dict(t.get("defaults", {})), "pairs": {k: dict(v) for k, v in t.get("pairs", {}).items()},
           "adhesion": dict(t.get("adhesion", {"model": "none"}))}
    if out["dynamic_column_as"] is not None:
        f.choice("interactions.dynamic_column_as", out["dynamic_column_as"], list(mat_mod.DYNAMIC_COLUMN_READINGS))
    for name, p in out["pairs"].items():
        for k in ("restitution", "friction_static", "source"):
            if k not in p:
                f.fail("interactions.pairs.%s.%s" % (name, k), "required (an explicit pair needs restitution, "
                       "friction_static and the source of the assumption)")
    a = out["adhesion"]
    extra = sorted(set(a) - _ADHESION_KEYS)
    if extra:
        f.fail("interactions.adhesion." + extra[0], "unknown field (allowed: %s)" % sorted(_ADHESION_KEYS))
    f.choice("interactions.adhesion.model", a.get("model", "none"), ["none", "jkr", "dmt"])
    if a.get("model", "none") != "none":
        a["surface_energy_J_m2"] = f.number("interactions.adhesion.surface_energy_J_m2", a.get("surface_energy_J_m2"),
                                            0.0, 1e4)
        f.choice("interactions.adhesion.surface_energy_convention", a.get("surface_energy_convention"),
                 ["per_surface", "work_of_adhesion"])
        for k in a.get("apply_to", ["particle_particle", "particle_wall"]):
            f.choice("interactions.adhesion.apply_to", k, ["particle_particle", "particle_wall"])
        if not isinstance(a.get("source"), str):
            f.fail("interactions.adhesion.source", "required: where the surface energy comes from (or that it is "
                   "an assumption swept by the study)")
    return out


def _check_sweep(f, sw, feed):
    allowed = {"component", "fractions", "surface_energy_J_m2", "realisations", "workers"}
    for k in sw:
        if k not in allowed:
            f.fail("sweep." + k, "unknown field (allowed: %s)" % sorted(allowed))
    mats = [c["material"] for c in feed["components"]]
    comp = f.choice("sweep.component", sw.get("component"), mats)
    fr = sw.get("fractions")
    if not isinstance(fr, list) or not fr:
        f.fail("sweep.fractions", "required: the levels of %s's mass fraction, in (0, 1]" % comp)
    fr = [f.number("sweep.fractions[%d]" % i, v, 0.0, 1.0, lo_open=True) for i, v in enumerate(fr)]
    gam = sw.get("surface_energy_J_m2", [])
    gam = [f.number("sweep.surface_energy_J_m2[%d]" % i, v, 0.0, 1e4) for i, v in enumerate(gam)]
    return {"component": comp, "fractions": fr, "surface_energy_J_m2": gam,
            "realisations": f.integer("sweep.realisations", sw.get("realisations", 3), 1, 1000)}


# ------------------------------------------------------------------------------------ one point

def point_of(study, fraction=None, surface_energy=None, realisation=1, design="nominal"):
    """The study with one sweep point applied: the swept component's mass fraction (the others share
    the rest in their own proportion), the adhesion's surface energy (0: no adhesion) and the feed seed."""
    st = copy.deepcopy(study)
    if fraction is not None:
        comp = st["sweep"]["component"]
        others = [c for c in st["feed"]["components"] if c["material"] != comp]
        rest = sum(c["mass_fraction"] for c in others)
        new = [dict(c, mass_fraction=fraction) for c in st["feed"]["components"] if c["material"] == comp]
        if fraction < 1.0:
            new += [dict(c, mass_fraction=(1.0 - fraction) * c["mass_fraction"] / rest) for c in others]
        st["feed"]["components"] = new
    if surface_energy is not None:
        a = st["interactions"]["adhesion"]
        if surface_energy == 0.0:
            st["interactions"]["adhesion"] = {"model": "none"}
        else:
            if a.get("model", "none") == "none":
                raise StudyError("%s: sweep.surface_energy_J_m2 needs [interactions.adhesion] with model, "
                                 "convention and source" % study["path"])
            a["surface_energy_J_m2"] = surface_energy
    st["feed"]["seed"] = study["feed"]["seed"] + realisation - 1
    if design == "redesign":
        st["geometry"] = st["redesign"]["geometry"]
    st["point"] = {"design": design, "fraction": fraction, "surface_energy_J_m2": surface_energy,
                   "realisation": realisation}
    return st


_CODE_DIGEST = None


def _code_digest():
    """SHA-256 of the engine module and the equipment sources: a stored point is reused only by the
    same code (computed once per process)."""
    global _CODE_DIGEST
    if _CODE_DIGEST is None:
        import hashlib
        import glob
        # the package folder (yadeext/equipment/study.py -> yadeext/); not the facade's __file__
        pkg = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
        h = hashlib.sha256()
        for f in sorted(glob.glob(os.path.join(pkg, "_yadeext*.so")) + glob.glob(os.path.join(pkg, "equipment", "*.py"))
                        + [os.path.join(pkg, "equipment", "..", "lab", "materials.py")]):
            with open(f, "rb") as fh:
                h.update(os.path.basename(f).encode() + b"\0" + fh.read())
        _CODE_DIGEST = h.hexdigest()
    return _CODE_DIGEST


def card_digests(study):
    """{card file: SHA-256 of its bytes} of the feed's material and size-distribution cards, the liner
    and every pair card the study's scene reads (a card that is not found: None; building the scene
    then names it)."""
    import hashlib
    lib = scene_setup.card_library(study)
    comps = study["feed"]["components"]
    names = sorted({c["material"] for c in comps})
    refs = set(names) | {c["psd_card"] for c in comps} | {study["feed"]["liner"]}
    paths = [lib.material_path(r) for r in sorted(refs)]
    pairs = set(itertools.combinations_with_replacement(names, 2)) | {(n, study["feed"]["liner"]) for n in names}
    paths += [lib.pair_path(a, b) for a, b in sorted(pairs)]
    out = {}
    for p in paths:
        if p is not None:
            with open(p, "rb") as fh:
                out[str(p)] = hashlib.sha256(fh.read()).hexdigest()
    return out


def point_key(study, engine="native"):
    """What decides a point's result: its study dict (without the file's path and the quick flag),
    the engine and the code; a stored summary with the same key is reused (resume)."""
    import hashlib
    # the sweep's levels, the redesign's text and the study's prose do not change a point's run
    d = {k: v for k, v in study.items() if k not in ("path", "quick", "sweep", "redesign", "description")}
    d["blockage"] = study["blockage"].describe()
    # the bytes of every card the point reads (found as the scene finds them: --materials DIR first),
    # so an edited card -- one's own, typically -- is not answered with a stored point
    d["card_digests"] = card_digests(study)
    text = json.dumps(plain(d), sort_keys=True) + engine + _code_digest()
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def _stored(out_dir, key):
    path = os.path.join(out_dir, "summary.json")
    try:
        with open(path) as fh:
            old = json.load(fh)
    except (OSError, ValueError):
        return None
    return old if old.get("point_key") == key else None


def run_point(study, out_dir, progress=True, write_outputs=True, engine="native"):
    """Run one point of a study (point_of) into out_dir; returns its summary (also summary.json). A
    summary.json there with the same point_key (same inputs, engine and code) is returned as it is."""
    key = point_key(study, engine)
    old = _stored(out_dir, key)
    if old is not None:
        return old
    if engine == "yade":
        return run_point_on_yade(study, out_dir, progress=progress, write_outputs=write_outputs)
    if engine != "native":
        raise ValueError("engine must be 'native' or 'yade', got %r" % (engine,))
    mod = EQUIPMENT[study["kind"]]
    os.makedirs(out_dir, exist_ok=True)
    dev = mod.build_device(study)
    scene, rec = dev.scene, dev.record
    run = study["run"]
    series = []
    vtk_dir = os.path.join(out_dir, "vtk")
    next_vtk = [0.0, 0]
    bar = ProgressLine(run["duration_s"], label=study["name"], particles=1) if progress else None
    # the progress line's rate uses the current particle count (the flow fills the chute over the run)
    wall_t0 = time.perf_counter()
    psteps = [0.0, scene.steps]

    def on_chunk(t, log):
        # particle-steps of the chunk just run, at the chunk's mean particle count
        n = scene.num_spheres
        psteps[0] += n * (scene.steps - psteps[1])
        psteps[1] = scene.steps
        series.append(dev.sample(t, log))
        if write_outputs and run["vtk_every_s"] > 0 and t >= next_vtk[0] - 1e-12:
            vtk_mod.write_step(scene, vtk_dir, next_vtk[1])
            next_vtk[0] += run["vtk_every_s"]
            next_vtk[1] += 1
        if bar:
            bar.particles = max(n, 1)
            bar.update(t - dev.t0, scene.steps - dev.steps0)

    log = run_flow(scene, run["duration_s"], run["chunk_s"], inflows=dev.inflows, sinks=dev.sinks,
                   meters=dev.meters, progress=on_chunk, initial_mass_kg=0.0)
    wall_s = time.perf_counter() - wall_t0
    if bar:
        bar.update(run["duration_s"], scene.steps - dev.steps0, force=True)
    if write_outputs:
        vtk_mod.write_step(scene, vtk_dir, next_vtk[1])
    summary = dev.summarise(series, log, wall_s, psteps[0])
    summary.update({"study": study["name"], "kind": study["kind"], "engine": engine, "point": study.get("point"),
                    "point_key": key,
                    "dt_s": dev.dt, "time_step": dev.time_step, "geometry": study["geometry"],
                    "interactions": rec["interactions"], "feed": study["feed"], "blockage_rule": study["blockage"].describe()})
    if write_outputs:
        write_rows_csv(os.path.join(out_dir, "timeseries.csv"), series)
        dev.plots(out_dir, series, summary)
    write_json_atomic(os.path.join(out_dir, "summary.json"), summary, indent=1)
    return summary


def run_point_on_yade(study, out_dir, progress=True, write_outputs=True):
    """One point as a real YADE scene (the chute: equipment/yade_chute.py, the feed as a single-layer
    schedule at belt speed, facet belts, the pulley under a RotationEngine, sinks; the roller screen:
    equipment/yade_screen.py, free-falling scheduled batches, the shafts under RotationEngines at the
    geometry's rpm); UnsupportedPhysicsError naming what YADE lacks before anything runs."""
    if study["kind"] == "roller_screen":
        from yadeext.equipment import yade_screen
        out = yade_screen.run_study_point(study, out_dir, progress=progress, write_outputs=write_outputs)
    elif study["kind"] == "transfer_chute":
        from yadeext.equipment import yade_chute
        out = yade_chute.run_point_yade(study, out_dir, progress=progress, write_outputs=write_outputs)
    else:
        from yadeext.description.yade_profile import UnsupportedPhysicsError
        raise UnsupportedPhysicsError("%s: the YADE mapping exists for the transfer chute and the roller screen only"
                                      % study["kind"])
    out.update({"study": study["name"], "kind": study["kind"], "point": study.get("point"),
                "geometry": study["geometry"], "feed": study["feed"], "blockage_rule": study["blockage"].describe()})
    out.pop("series", None)
    write_json_atomic(os.path.join(out_dir, "summary.json"), out, indent=1)
    return out


# ------------------------------------------------------------------------------------ the sweep

def sweep_points(study):
    """[(design, fraction, surface energy, realisation)] of the study's sweep (both designs if a redesign
    is given)."""
    sw = study["sweep"]
    if not sw:
        return []
    gam = sw["surface_energy_J_m2"] or [None]
    designs = ["nominal"] + (["redesign"] if study["redesign"] else [])
    return [(d, fr, g, k) for d in designs for fr in sw["fractions"] for g in gam
            for k in range(1, sw["realisations"] + 1)]


def _point_dir(out_dir, design, fr, g, k):
    tag = "%s_f%03d_g%s_r%d" % (design, round(100 * fr), "none" if g is None else ("%g" % g).replace(".", "p"), k)
    return os.path.join(out_dir, "sweep", tag)


def _run_sweep_point(args):
    """One sweep point; a point whose run stops on a physics guard (a blow-up, an overlap beyond
    max_overlap_fraction) is recorded as failed with its reason (failed.json) and the sweep goes on; the
    report lists it."""
    from yadeext.core.errors import PhysicsError
    study, out, design, fr, g, k, engine = args
    st = point_of(study, fr, g, k, design)
    d = _point_dir(out, design, fr, g, k)
    try:
        return run_point(st, d, progress=False, write_outputs=False, engine=engine)
    except PhysicsError as e:
        rec = {"point": st["point"], "failed": str(e), "point_key": point_key(st, engine)}
        os.makedirs(d, exist_ok=True)
        write_json_atomic(os.path.join(d, "failed.json"), rec, indent=1)
        return rec


def rebuild_report(study, out_dir, engine="native"):
    """summary.json, sweep.csv, the sweep's plots and report.md of out_dir made again from the points
    stored there (nominal/summary.json, sweep/<point>/summary.json or failed.json) with the current code's
    summary and report, running nothing: for a report whose summary code changed after the run (the
    points' own summaries, made by the code that ran them, are read as they are). Returns the summary."""
    with open(os.path.join(out_dir, "nominal", "summary.json")) as fh:
        nominal = json.load(fh)
    summary = {k: nominal[k] for k in ("particles", "simulated_s", "particle_steps_per_s", "mass_in_kg", "mass_out_kg",
                                       "mass_flow_in_kg_s", "mass_flow_out_kg_s")}
    summary.update({"study": study["name"], "kind": study["kind"], "engine": engine, "quick": study["quick"],
                    "nominal": nominal, "outputs": EQUIPMENT[study["kind"]].OUTPUT_KEYS,
                    "rebuilt_from_stored_points": True})
    points = sweep_points(study)
    if points:
        rows = []
        for design, fr, g, k in points:
            d = _point_dir(out_dir, design, fr, g, k)
            for name in ("summary.json", "failed.json"):
                if os.path.isfile(os.path.join(d, name)):
                    with open(os.path.join(d, name)) as fh:
                        rows.append(json.load(fh))
                    break
            else:
                raise StudyError("%s: no stored result for the point %s (run the study first)" % (out_dir, d))
        table = EQUIPMENT[study["kind"]].sweep_table(rows)
        summary["sweep"] = EQUIPMENT[study["kind"]].sweep_summary(study, table)
        write_rows_csv(os.path.join(out_dir, "sweep.csv"), table)
        EQUIPMENT[study["kind"]].sweep_plots(out_dir, study, table)
    write_json_atomic(os.path.join(out_dir, "summary.json"), summary, indent=1)
    write_text_atomic(os.path.join(out_dir, "report.md"), EQUIPMENT[study["kind"]].report(study, summary))
    return summary


def run_study(study, out_dir, engine="native", progress=True, workers=1):
    """The nominal point with every output, then the sweep (if any); summary.json, sweep.csv, plots and
    report.md in out_dir. Returns the summary."""
    if engine == "yade" and study["kind"] == "roller_screen" and sweep_points(study):
        from yadeext.description.yade_profile import UnsupportedPhysicsError
        raise UnsupportedPhysicsError("%s: [sweep]: the roller screen's design sweep runs on the native engine only (its "
                                      "metrics -- p99 torques, bearing loads, locking events -- need the torque-limited "
                                      "drives and loads YADE's variant lacks); on YADE run a study file without [sweep]"
                                      % study["path"])
    os.makedirs(out_dir, exist_ok=True)
    nominal = run_point(point_of(study), os.path.join(out_dir, "nominal"), progress=progress, engine=engine)
    summary = {k: nominal[k] for k in ("particles", "simulated_s", "particle_steps_per_s", "mass_in_kg", "mass_out_kg",
                                       "mass_flow_in_kg_s", "mass_flow_out_kg_s")}
    summary.update({"study": study["name"], "kind": study["kind"], "engine": engine, "quick": study["quick"],
                    "nominal": nominal, "outputs": EQUIPMENT[study["kind"]].OUTPUT_KEYS})
    points = sweep_points(study)
    rows = []
    if points:
        t0 = time.perf_counter()
        args = [(study, out_dir) + p + (engine,) for p in points]
        done = 0

        def note(res):
            nonlocal done
            done += 1
            rows.append(res)
            if progress:
                el = time.perf_counter() - t0
                sys.stderr.write("[sweep] %d/%d points  elapsed %.0f s  ETA %.0f s\n"
                                 % (done, len(points), el, el * (len(points) - done) / done))
        if workers > 1:
            from concurrent.futures import ProcessPoolExecutor
            import multiprocessing
            with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as ex:
                for res in ex.map(_run_sweep_point, args):
                    note(res)
        else:
            for a in args:
                note(_run_sweep_point(a))
        table = EQUIPMENT[study["kind"]].sweep_table(rows)
        summary["sweep"] = EQUIPMENT[study["kind"]].sweep_summary(study, table)
        write_rows_csv(os.path.join(out_dir, "sweep.csv"), table)
        EQUIPMENT[study["kind"]].sweep_plots(out_dir, study, table)
    write_json_atomic(os.path.join(out_dir, "summary.json"), summary, indent=1)
    if engine == "yade":
        from yadeext.equipment import yade_chute, yade_screen
        text = (yade_screen if study["kind"] == "roller_screen" else yade_chute).report_yade(study, summary)
    else:
        text = EQUIPMENT[study["kind"]].report(study, summary)
    write_text_atomic(os.path.join(out_dir, "report.md"), text)
    return summary
