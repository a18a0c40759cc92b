"""Study files (``yadeext calibrate <study.toml>``, docs/calibration.md) and what a study's data needs.

    study = load_study("studies/calibration/hematite_friable/study.toml")   # or quick=True
    data = load_data(study)            # its measurements, selected and checked against the study

A study names the measured data, the simulation of every test in it (a repose-test file plus
overrides), the parameters to fit (range, the test-file paths they set), the condition columns the
simulation applies and the budget. load_study checks it in one pass; the layers below trust it.
The cases and groups of the data (which rows share a simulation, which share a surrogate) and
build_run (the test dict of one run) are here too.
"""
import copy
import math
import os

from yadeext.calibration.model import Model, Parameter, StudyFileError
from yadeext.lab import materials as mat_mod
from yadeext.lab import measurements as meas_mod
from yadeext.lab.angle import DEFAULT_CONVENTION
from yadeext.lab import repose
from yadeext.lab.rigs import RIG_DEFAULTS, other_unit, without_resized
from yadeext.util import Fields, read_toml

__all__ = ["StudyFileError", "QUANTITIES", "load_study", "check_study", "load_data", "set_path", "get_path",
           "modelled_conditions", "case_of", "group_of", "group_name", "build_run", "reading_key",
           "simulated_value", "test_convention", "override_rows"]

# quantities a run returns (yadeext.executor.simulate): measurement rows must ask for one of these
QUANTITIES = ("angle_of_repose_deg", "bulk_density_kg_m3")



def _fail(path, field, msg):
    Fields(path, StudyFileError).fail(field, msg)


def _num(path, field, v, lo, hi, integer=False):
    return Fields(path, StudyFileError).number(field, v, lo, hi, integer=integer)


# ----------------------------------------------------------------------------- paths in a test dict

def set_path(d, path, value):
    """d["a"]["b"]["c"] = value for path "a.b.c", making the tables on the way."""
    keys = path.split(".")
    for k in keys[:-1]:
        d = d.setdefault(k, {})
        if not isinstance(d, dict):
            raise KeyError(path)
    d[keys[-1]] = value


def get_path(d, path, default=None):
    for k in path.split("."):
        if not isinstance(d, dict) or k not in d:
            return default
        d = d[k]
    return d


# the test-file paths a parameter or condition may set: a typo would otherwise set nothing
_SETTABLE_PREFIXES = ("interaction.particle_particle.", "interaction.particle_wall.", "rig.",
                      "particles.", "materials.wall", "materials.particle", "run.")


# ----------------------------------------------------------------------------- the study file

_STUDY_SECTIONS = {"study", "tests", "parameters", "conditions", "calibration", "fixed", "quick", "loop"}
_CALIBRATION_DEFAULTS = {"design": "sobol", "initial_runs": 8, "max_runs": 32, "batch_size": 2,
                         "criterion_relative": 0.05, "seed": 1, "noise_floor": 0.5,
                         "candidates": 2048, "posterior_samples": 8192, "ei_tolerance": 0.01,
                         "verify_packings": 1}


def load_study(path, quick=False, card_folders=()):
    """Read and check a study file; with quick=True its [quick] table overrides [calibration] and
    the tests' overrides (the study says what a quick run is). card_folders (``--materials DIR``):
    searched for cards before each test's own; they travel in each test dict to the workers."""
    path = os.fspath(path)
    return check_study(read_toml(path, "study file", StudyFileError), path, quick=quick, card_folders=card_folders)


def _merge(a, b):
    out = copy.deepcopy(a)
    for k, v in b.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _merge_overrides(base, ov):
    """_merge of overrides onto a test (or of [quick]'s onto the study's): a rig size the overrides give
    in the other unit (metres or d_max) replaces the base's (rigs.without_resized)."""
    if isinstance(base, dict) and isinstance(ov, dict) and isinstance(base.get("rig"), dict) \
            and isinstance(ov.get("rig"), dict):
        base = dict(base, rig=without_resized(base["rig"], ov["rig"]))
    return _merge(base, ov)


def _check_settable(path, field, target):
    if not isinstance(target, str) or not any(target == p.rstrip(".") or target.startswith(p)
                                               for p in _SETTABLE_PREFIXES):
        _fail(path, field, "must be a test-file path starting with one of %s, got %r"
              % (list(_SETTABLE_PREFIXES), target))


def _study_relative_cards(ov, base):
    """Card folders and cards by path in a study's overrides are relative to the study file (the
    test file's own are relative to the test file): made absolute here, before the merge."""
    m = ov.get("materials")
    if not isinstance(m, dict):
        return ov
    m = dict(m)
    if isinstance(m.get("card_folders"), list):
        m["card_folders"] = [os.path.join(base, d) if isinstance(d, str) else d for d in m["card_folders"]]
    for k in ("particle", "wall"):
        if isinstance(m.get(k), str) and mat_mod.is_card_path(m[k]):
            m[k] = os.path.join(base, m[k])
    return dict(ov, materials=m)


def check_study(raw, path="<study>", quick=False, card_folders=()):
    raw = copy.deepcopy(raw)
    base = os.path.dirname(os.path.abspath(path))
    for sec in raw:
        if sec not in _STUDY_SECTIONS:
            _fail(path, sec, "unknown section (allowed: %s)" % sorted(_STUDY_SECTIONS))
    if quick:
        q = raw.get("quick")
        if not isinstance(q, dict):
            _fail(path, "quick", "--quick needs a [quick] table in the study file")
        for k in q:
            if k not in ("calibration", "tests"):
                _fail(path, "quick." + k, "unknown key (allowed: calibration, tests)")
        raw["calibration"] = _merge(raw.get("calibration", {}), q.get("calibration", {}))
        tests = raw.get("tests", {})
        for name, qt in (q.get("tests") or {}).items():
            ov = tests.get(name, {}).get("overrides") if isinstance(tests.get(name), dict) else None
            if isinstance(qt, dict) and isinstance(ov, dict) and isinstance(qt.get("overrides"), dict):
                tests[name]["overrides"] = _merge_overrides(ov, qt["overrides"])
        raw["tests"] = _merge(tests, q.get("tests", {}))
    st = raw.get("study", {})
    for k in st:
        if k not in ("name", "description", "data", "select"):
            _fail(path, "study." + k, "unknown key (allowed: data, description, name, select)")
    for k in ("name", "data"):
        if not isinstance(st.get(k), str) or not st.get(k):
            _fail(path, "study." + k, "is required (a string)")
    data_path = os.path.normpath(os.path.join(base, st["data"]))
    select = st.get("select", {})
    if not isinstance(select, dict):
        _fail(path, "study.select", "must be a table of column = value or [values]")
    # tests: test column value -> test file + overrides
    tests = raw.get("tests", {})
    if not tests:
        _fail(path, "tests", "at least one [tests.<name>] table is required")
    checked_tests = {}
    for name, t in tests.items():
        f = "tests.%s" % name
        if not isinstance(t, dict) or not isinstance(t.get("file"), str):
            _fail(path, f + ".file", "is required (the repose-test file, relative to the study file)")
        for k in t:
            if k not in ("file", "overrides"):
                _fail(path, "%s.%s" % (f, k), "unknown key (allowed: file, overrides)")
        tfile = os.path.normpath(os.path.join(base, t["file"]))
        ov = t.get("overrides", {})
        if not isinstance(ov, dict):
            _fail(path, f + ".overrides", "must be a table (sections of the test file)")
        ov = _study_relative_cards(ov, base)
        # the test file with the study's overrides, checked once (errors name the study's table, its
        # overrides if there are any, and the test file)
        try:
            raw_test = read_toml(tfile, "test file", repose.TestFileError)
            merged = repose.check_test(dict(_merge_overrides(raw_test, ov), _path=tfile), card_folders=card_folders)
        except repose.TestFileError as e:
            raise StudyFileError("%s: %s: %s" % (path, f + (".overrides" if ov else ".file"), e)) from None
        if merged.cards.is_blend:
            # the calibration's effects, tables and loop read one particle card and the two role pairs
            _fail(path, f + ".file", "%s names the blend %r: a blend is not calibrated yet (issue 17, item 5: its "
                  "cylinder lift runs with `yadeext run`, studies/blend_60_40_lift/)" % (tfile, merged.cards.particle.name))
        checked_tests[name] = {"file": tfile, "test": merged, "overrides": ov}
    # parameters
    params = []
    for name, p in raw.get("parameters", {}).items():
        f = "parameters." + name
        if not name.isidentifier():
            _fail(path, f, "a parameter name must be an identifier")
        for k in p:
            if k not in ("range", "sets", "scale", "doc", "unit"):
                _fail(path, "%s.%s" % (f, k), "unknown key (allowed: doc, range, scale, sets, unit)")
        r = p.get("range")
        if (not isinstance(r, list) or len(r) != 2 or not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                               and math.isfinite(x) for x in r) or not r[0] < r[1]):
            _fail(path, f + ".range", "must be [lo, hi] with lo < hi, got %r" % (r,))
        scale = p.get("scale", "linear")
        if scale not in ("linear", "log"):
            _fail(path, f + ".scale", "must be 'linear' or 'log', got %r" % scale)
        if scale == "log" and r[0] <= 0:
            _fail(path, f + ".range", "a log-scale range must be > 0, got %r" % (r,))
        sets = p.get("sets")
        if isinstance(sets, str):
            sets = [sets]
        if not isinstance(sets, list) or not sets:
            _fail(path, f + ".sets", "is required: the test-file path(s) it sets, e.g. "
                  "'interaction.particle_particle.friction_static'")
        for i, s in enumerate(sets):
            _check_settable(path, "%s.sets[%d]" % (f, i), s)
        params.append(Parameter(name, r[0], r[1], sets, scale, p.get("doc", ""), p.get("unit", "")))
    if not params:
        _fail(path, "parameters", "at least one [parameters.<name>] table is required")
    fixed = raw.get("fixed", {})
    for k in fixed:
        _check_settable(path, "fixed." + k, k)
    conditions = {}
    for col, c in raw.get("conditions", {}).items():
        f = "conditions." + col
        sets = c.get("sets") if isinstance(c, dict) else None
        if isinstance(sets, str):
            sets = [sets]
        if not isinstance(sets, list) or not sets:
            _fail(path, f + ".sets", "is required: the test-file path(s) the column's value is written to")
        for i, s in enumerate(sets):
            _check_settable(path, "%s.sets[%d]" % (f, i), s)
        for k in c:
            if k not in ("sets", "doc"):
                _fail(path, "%s.%s" % (f, k), "unknown key (allowed: doc, sets)")
        conditions[col] = {"sets": sets, "doc": c.get("doc", "")}
    cal = dict(_CALIBRATION_DEFAULTS, **raw.get("calibration", {}))
    for k in cal:
        if k not in _CALIBRATION_DEFAULTS:
            _fail(path, "calibration." + k, "unknown key (allowed: %s)" % sorted(_CALIBRATION_DEFAULTS))
    if cal["design"] not in ("sobol", "lhs"):
        _fail(path, "calibration.design", "must be 'sobol' or 'lhs', got %r" % cal["design"])
    cal["initial_runs"] = _num(path, "calibration.initial_runs", cal["initial_runs"], 2, 10000, True)
    cal["max_runs"] = _num(path, "calibration.max_runs", cal["max_runs"], 2, 100000, True)
    cal["batch_size"] = _num(path, "calibration.batch_size", cal["batch_size"], 1, 256, True)
    cal["criterion_relative"] = _num(path, "calibration.criterion_relative", cal["criterion_relative"], 1e-4, 1.0)
    cal["seed"] = _num(path, "calibration.seed", cal["seed"], 0, 2 ** 31 - 1, True)
    cal["noise_floor"] = _num(path, "calibration.noise_floor", cal["noise_floor"], 1e-6, 1e6)
    cal["candidates"] = _num(path, "calibration.candidates", cal["candidates"], 64, 1 << 20, True)
    cal["posterior_samples"] = _num(path, "calibration.posterior_samples", cal["posterior_samples"], 256, 1 << 22, True)
    cal["ei_tolerance"] = _num(path, "calibration.ei_tolerance", cal["ei_tolerance"], 0.0, 1e6)
    cal["verify_packings"] = _num(path, "calibration.verify_packings", cal["verify_packings"], 1, 64, True)
    study = {"_path": os.path.abspath(path), "name": st["name"], "description": st.get("description", ""),
             "data": data_path, "select": select, "tests": checked_tests, "calibration": cal,
             "conditions": conditions, "model": Model(params, (), fixed), "raw": raw}
    return study


def load_data(study, data_path=None):
    """The study's measurements (or those of data_path), selected and checked against the study."""
    path = data_path or study["data"]
    data = meas_mod.load_measurements(path)
    sel = {k: v for k, v in study["select"].items()}
    if sel:
        data = data.select(**sel)
    if len(data) == 0:
        raise StudyFileError("%s: study.select %r leaves no rows of %s" % (study["_path"], sel, path))
    for m in data:
        if m.test not in study["tests"]:
            raise StudyFileError("%s: row %d (%s): test %r has no simulation in the study (tests: %s); "
                                 "add a [tests.%s] table or leave the row out with study.select"
                                 % (path, m.row, m.id, m.test, sorted(study["tests"]), m.test))
        if m.quantity not in QUANTITIES:
            raise StudyFileError("%s: row %d (%s): quantity %r is not one a run returns (%s)"
                                 % (path, m.row, m.id, m.quantity, list(QUANTITIES)))
        for col in study["conditions"]:
            # a modelled condition the data has no column for is not applied (the test's own value)
            if col in data.condition_names and m.conditions.get(col) is None:
                raise StudyFileError("%s: row %d (%s): condition %r is modelled by the study "
                                     "([conditions.%s]) but empty on this row" % (path, m.row, m.id, col, col))
    return data


# ----------------------------------------------------------------------------- cases and groups

def modelled_conditions(study, conditions):
    # None: the data has no such column (load_data refuses empty cells in a column it has)
    return {c: conditions[c] for c in sorted(study["conditions"]) if conditions.get(c) is not None}


def case_of(study, model, m):
    """(test, modelled conditions, effect conditions): what a row's simulation depends on."""
    eff_cond = {e.condition: m.conditions.get(e.condition) for e in model.effects if e.form != "constant"}
    return (m.test, tuple(sorted(modelled_conditions(study, m.conditions).items())), tuple(sorted(eff_cond.items())))


def test_convention(study, test_name):
    """The angle convention a study's test reads ([measure] convention)."""
    return study["tests"][test_name]["test"].get("measure", {}).get("convention", DEFAULT_CONVENTION)


def reading_key(study, m):
    """What a row's simulated value is read from: its quantity, or "quantity@convention" for an angle
    row read under another convention than its test's (result.json's angles.<convention>.mean_deg).
    A row marked "unknown" is given a convention by the driver (one calibration per convention)."""
    if m.convention in (None, test_convention(study, m.test)):
        return m.quantity
    if m.convention == "unknown":
        raise ValueError("row %s: convention 'unknown' must be resolved by calibrate() (one pass per convention)"
                         % m.id)
    return "%s@%s" % (m.quantity, m.convention)


def simulated_value(res, key):
    """A run's value for a reading_key (None when the run has none)."""
    if "@" not in key:
        return res.get(key)
    _, convention = key.split("@", 1)
    a = (res.get("angles") or {}).get(convention) or {}
    return a.get("mean_deg")


def group_of(study, m):
    """Rows whose runs share a surrogate: test, reading (quantity, convention) and the string-valued
    modelled conditions."""
    s = tuple((c, v) for c, v in sorted(modelled_conditions(study, m.conditions).items()) if isinstance(v, str))
    return (m.test, reading_key(study, m), s)


def group_name(g):
    test, q, s = g
    return "/".join([test, q] + ["%s=%s" % kv for kv in s])


def build_run(study, model, test_name, theta_inputs, modelled):
    """The test dict of one run: the study's test, the fixed paths, the modelled conditions and the
    effective parameter values."""
    t = copy.deepcopy(study["tests"][test_name]["test"])
    for pth, v in model.fixed_paths().items():
        set_path(t, pth, v)
    for col, v in modelled.items():
        for pth in study["conditions"][col]["sets"]:
            set_path(t, pth, v)
    paths = model.input_paths()
    for name, v in theta_inputs.items():
        for pth in paths[name]:
            set_path(t, pth, float(v))
    return t


def _flatten(d, prefix=""):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict) and v:
            out.update(_flatten(v, prefix + k + "."))
        else:
            out[prefix + k] = v
    return out


def override_rows(study, model=None):
    """What the study changes in its test files ([tests.<test>] overrides, after --quick, and [fixed]):
    {test: [{"path", "value", "file_value", "in_file", "file_path"}]}; file_value is the test file's own
    value (file_path: its field, the same size in the other unit where the file gives it so), or the
    default check_test fills in when the file does not set it (in_file False). The report prints
    it, so a reduced rig is never silent."""
    out = {}
    for name, t in study["tests"].items():
        raw = read_toml(t["file"], "test file", repose.TestFileError)
        try:
            own = repose.check_test(dict(raw, _path=t["file"]))
        except (repose.TestFileError, ValueError, OSError):
            own = {}  # the file alone is incomplete (the study completes it): no default to show
        rows = []
        changes = dict(_flatten(t["overrides"]))
        changes.update((model or study["model"]).fixed_paths())
        for pth, v in changes.items():
            missing = object()
            fv = get_path(raw, pth, missing)
            file_path = pth
            if fv is missing and pth.startswith("rig.") and other_unit(pth[4:]):
                # the file gives this size in the other unit (metres or d_max): the override replaced it
                file_path = "rig." + other_unit(pth[4:])
                fv = get_path(raw, file_path, missing)
                if fv is missing:
                    file_path = pth
            in_file = fv is not missing
            if in_file:
                default = fv
            else:
                default = get_path(own, pth)
                kind = get_path(raw, "test.kind")
                if default is None and pth.startswith("rig.") and kind in RIG_DEFAULTS:
                    # a rig parameter the file leaves to its rig's parameter file (geometry/<kind>.toml)
                    default = RIG_DEFAULTS[kind].get(pth[4:], (None,))[0]
            rows.append({"path": pth, "value": v, "in_file": in_file, "file_value": default, "file_path": file_path})
        out[name] = rows
    return out
