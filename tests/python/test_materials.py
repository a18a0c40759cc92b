"""Material and pair cards (materials/*.toml) and their loader yadeext.materials.

The shipped numbers are checked twice: against literal seed-table values written here, and against
the tables parsed out of the seed paper's text (when the seed file is present)."""

import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
PYDIR = REPO / "yade-ext" / "python"
if str(PYDIR) not in sys.path:
    sys.path.insert(0, str(PYDIR))

from yadeext import materials as M  # noqa: E402

CARDS = REPO / "materials"
# the seed text sits beside the project (../shared/seed/); the cards are also checked against numbers
# committed here (TABLE4_MM, TABLE5, TABLE6), which need no file outside the repository
SEED = REPO.parent / "shared" / "seed" / "000_c9ba2345c0f7a36a.txt"
SEED_DATA_MD = REPO / "docs" / "seed_data.md"

MATERIALS = {"hematite_friable", "hematite_jp", "canga", "canga_thick", "steel", "blend_hematite40_canga60",
             "blend_hematite40_canga60_top80"}
PAIRS = {("hematite_friable", "hematite_friable"), ("hematite_friable", "steel"),
         ("canga", "hematite_friable"), ("canga", "canga"), ("canga", "steel")}

# Literal seed values (docs/seed_data.md transcribes the same tables).
TABLE1 = {
    "hematite_friable": dict(Fe=67.27, SiO2=1.66, P=0.015, Al2O3=0.47, Mn=0.044, TiO2=0.020, CaO=0.01, MgO=0.125,
                             PPC=1.07),
    "hematite_jp": dict(Fe=66.99, SiO2=1.06, P=0.013, Al2O3=0.70, Mn=0.16, TiO2=0.039, CaO=0.014, MgO=0.056,
                        PPC=2.15),
    "canga": dict(Fe=48.78, SiO2=0.25, P=0.144, Al2O3=16.66, Mn=0.042, TiO2=2.433, CaO=0.01, MgO=0.28, PPC=11.20),
}
TABLE2 = {"hematite_friable": (2600, 0.24e9, 0.3), "canga": (1720, 0.1e9, 0.27), "steel": (7850, 100e9, 0.3)}
TABLE3_MM = [(20, 2), (22.5, 16), (25, 50), (27.5, 84), (30, 98), (32.5, 100)]
TABLE4_MM = {"hematite": [(20, 5), (40, 80), (50, 100)], "canga": [(20, 40), (40, 72), (50, 100)],
             "canga_thick": [(20, 45), (40, 78), (50, 100)]}
# (static, "Dynamic Friction" column, adhesive distance mm, restitution)
TABLE5 = {("hematite_friable", "hematite_friable"): (0.99, 0.98, 1, 0.3),
          ("hematite_friable", "steel"): (0.56, 0.46, 10, 0.1)}
TABLE6 = {("hematite_friable", "hematite_friable"): (2.88, 2.55, 8, 0.1),
          ("hematite_friable", "steel"): (0.56, 0.46, 10, 0.1),
          ("canga", "hematite_friable"): (3.78, 2.88, 8, 0.1),
          ("canga", "canga"): (0.3, 0.3, 0.1, 0.3)}


def psd_as_mm(psd):
    return [(round(s * 1e3, 9), round(p * 100, 9)) for s, p in zip(psd["sizes_m"], psd["passing_fraction"])]


def set_tuple(s):
    return (s["friction_static"], s["dynamic_column"], s["adhesive_distance_mm"], s["restitution"])


# ---------------------------------------------------------------- shipped cards

def test_every_shipped_card_loads_and_passes_the_schema():
    assert M.MATERIALS_DIR.resolve() == CARDS.resolve() or "YADEEXT_MATERIALS_DIR" in os.environ
    assert set(M.list_materials(CARDS)) == MATERIALS
    assert set(M.list_pairs(CARDS)) == PAIRS
    for n in MATERIALS:
        c = M.load_material(n, CARDS)
        assert c.name == n and c.path == CARDS / f"{n}.toml"
        if c.psd is not None:
            s, p = c.psd["sizes_m"], c.psd["passing_fraction"]
            assert s == sorted(s) and all(0 <= x <= 1 for x in p) and p[-1] == 1.0
    for a, b in PAIRS:
        assert M.load_pair(b, a, CARDS).name == M.load_pair(a, b, CARDS).name == f"{a}__{b}"


def test_material_numbers_equal_seed_tables_1_to_4():
    for n, (rho, E, nu) in TABLE2.items():
        c = M.load_material(n, CARDS)
        assert (c.density_kg_m3, c.young_modulus_Pa, c.poisson_ratio) == (rho, E, nu)
        assert c.simulatable and "Table 2" in c.sources["density_kg_m3"]
    for n, chem in TABLE1.items():
        c = M.load_material(n, CARDS)
        assert c.chemistry["mass_percent"] == chem and "Table 1" in c.chemistry["source"]
    assert M.load_material("steel", CARDS).chemistry is None
    hf = M.load_material("hematite_friable", CARDS)
    assert psd_as_mm(hf.psd) == TABLE3_MM and "Table 3" in hf.psd["source"]
    canga = M.load_material("canga", CARDS)
    assert psd_as_mm(canga.psd) == TABLE4_MM["canga"] and "Table 4" in canga.psd["source"]
    thick = M.load_material("canga_thick", CARDS)
    assert psd_as_mm(thick.psd) == TABLE4_MM["canga_thick"]
    assert not thick.simulatable and set(thick.missing) == {"density_kg_m3", "young_modulus_Pa",
                                                            "poisson_ratio", "chemistry"}
    blend = M.load_material("blend_hematite40_canga60", CARDS)
    assert blend.kind == "blend" and blend.components == (("hematite_friable", 0.4), ("canga", 0.6))
    assert psd_as_mm(blend.component_psds["hematite_friable"]) == TABLE4_MM["hematite"]
    assert psd_as_mm(blend.component_psds["canga"]) == TABLE4_MM["canga"]
    assert blend.simulatable and blend.density_kg_m3 is None and blend.psd is None


def test_pair_numbers_equal_seed_tables_5_and_6():
    for table, rows in (("table5", TABLE5), ("table6", TABLE6)):
        for pair, row in rows.items():
            s = M.load_pair(*pair, CARDS).sets[table]
            assert set_tuple(s) == row, (pair, table)
            assert all(table.replace("table", "Table ") in v for v in s["sources"].values())
    # §5's hematite-hematite combination (conflict 2): Table 5's friction and distance with e = 0.1.
    assert set_tuple(M.load_pair("hematite_friable", "hematite_friable", CARDS).sets["conclusions"]) == \
        (0.99, 0.98, 1, 0.1)
    assert M.load_pair("canga", "steel", CARDS).sets == {}


def _seed_table(text, n):
    """Rows of seed Table n: tab-separated, decimal commas and % signs removed."""
    lines = text.splitlines()
    start = next(i for i, l in enumerate(lines) if l.startswith(f"Table {n}."))
    rows = []
    for l in lines[start + 2:]:
        if not l.strip():
            break
        rows.append([c.strip() for c in l.split("\t")])
    return rows


def _num(cell):
    cell = cell.replace(",", ".").replace("%", "").strip()
    return float(cell)


@pytest.mark.skipif(not SEED.is_file(), reason="seed text not beside the project (../shared/seed/); the committed tables are checked by the other tests")
def test_cards_equal_the_tables_parsed_from_the_seed_text():
    text = SEED.read_text(encoding="utf-8")
    sub = str.maketrans("₀₁₂₃₄₅₆₇₈₉", "0123456789")
    t1 = _seed_table(text, 1)
    analytes = [h.translate(sub).replace(" ", "") for h in t1[1][1:]]
    rows1 = {r[0]: [_num(x) for x in r[1:]] for r in t1[2:]}
    for n, label in (("hematite_friable", "Hematite Friable"), ("hematite_jp", "Hematite JP"), ("canga", "Canga")):
        row = next(v for k, v in rows1.items() if label in k)
        assert M.load_material(n, CARDS).chemistry["mass_percent"] == dict(zip(analytes, row))

    t2 = {r[0].split(",")[0]: [_num(x) for x in r[1:]] for r in _seed_table(text, 2)[1:]}
    for col, n in enumerate(("hematite_friable", "canga", "steel")):
        c = M.load_material(n, CARDS)
        assert c.density_kg_m3 == t2["Density"][col]
        assert math.isclose(c.young_modulus_Pa, t2["Young’s Modulus"][col] * 1e9, rel_tol=1e-15)
        assert c.poisson_ratio == t2["Poisson Modulus"][col]

    t3 = sorted((_num(r[0].split(",")[0]), _num(r[1])) for r in _seed_table(text, 3)[1:])
    assert psd_as_mm(M.load_material("hematite_friable", CARDS).psd) == t3
    t4 = _seed_table(text, 4)[1:]
    col4 = lambda j: sorted((_num(r[0].split(",")[0]), _num(r[j])) for r in t4)
    blend = M.load_material("blend_hematite40_canga60", CARDS)
    assert psd_as_mm(blend.component_psds["hematite_friable"]) == col4(1)
    assert psd_as_mm(M.load_material("canga", CARDS).psd) == col4(2) == psd_as_mm(blend.component_psds["canga"])
    assert psd_as_mm(M.load_material("canga_thick", CARDS).psd) == col4(3)

    who = {"Hematite": "hematite_friable", "Canga": "canga", "Steel": "steel"}

    def rows56(n):
        out = {}
        for r in _seed_table(text, n)[1:]:
            names = [who[w] for w in re.findall(r"Hematite|Canga|Steel", re.search(r"\((.*)\)", r[0]).group(1))]
            key = tuple(sorted(names * 2 if len(names) == 1 else names))   # "(Ore Canga)": canga with itself
            out[key] = tuple(_num(x) for x in r[1:5])
        return out
    for table, parsed, expected in (("table5", rows56(5), TABLE5), ("table6", rows56(6), TABLE6)):
        assert set(parsed) == set(expected)
        for pair, row in parsed.items():
            assert set_tuple(M.load_pair(*pair, CARDS).sets[table]) == row, (table, pair)


def test_every_number_names_its_source_and_conflicts_exist():
    known = {int(m) for m in re.findall(r"^(\d+)\. \*\*", SEED_DATA_MD.read_text(encoding="utf-8"), re.M)}
    assert known == set(range(1, 11))
    conflict_strings = []
    for n in MATERIALS:
        c = M.load_material(n, CARDS)
        for f in ("density_kg_m3", "young_modulus_Pa", "poisson_ratio", "psd", "chemistry"):
            assert (getattr(c, f) is None) == (f not in c.sources), (n, f)
        assert all(re.search(r"seed (Table \d|§\d)", s) for s in c.sources.values()), c.sources
        conflict_strings += c.conflicts
    for pair in PAIRS:
        p = M.load_pair(*pair, CARDS)
        for s in p.sets.values():
            assert set(s["sources"]) == {"friction_static", "dynamic_column", "adhesive_distance_mm", "restitution"}
            assert all(re.search(r"seed (Table \d|§\d)", v) for v in s["sources"].values())
            conflict_strings += s["conflicts"]
        conflict_strings += p.conflicts
    used = {int(m) for m in re.findall(r"conflict (\d+):", " ".join(conflict_strings))}
    assert used and used <= known


def test_conflicts_sit_beside_the_numbers_they_touch():
    has = lambda confl, field, n: any(c.startswith(f"{field}: conflict {n}:") for c in confl)
    hf = M.load_material("hematite_friable", CARDS)
    assert has(hf.conflicts, "density_kg_m3", 6) and has(hf.conflicts, "psd", 5)
    blend = M.load_material("blend_hematite40_canga60", CARDS)
    assert has(blend.conflicts, "components.hematite_friable.psd", 5)
    hh = M.load_pair("hematite_friable", "hematite_friable", CARDS).sets
    assert has(hh["table5"]["conflicts"], "restitution", 2) and has(hh["table6"]["conflicts"], "friction_static", 3)
    for pair in PAIRS - {("canga", "steel")}:
        for s in M.load_pair(*pair, CARDS).sets.values():
            assert has(s["conflicts"], "dynamic_column", 1), pair
            assert has(s["conflicts"], "adhesive_distance_mm", 7), pair
    assert any("conflict 8:" in c for c in M.load_pair("canga", "steel", CARDS).conflicts)


# ---------------------------------------------------------------- readings, refusals, derived values

def test_the_two_readings_of_the_dynamic_column():
    p = M.load_pair("steel", "hematite_friable", CARDS)
    d = p.parameters("table5", "dynamic_friction")
    assert (d["friction_static"], d["friction_dynamic"], d["rolling_friction"]) == (0.56, 0.46, None)
    assert d["restitution"] == 0.1 and math.isclose(d["adhesive_distance_m"], 0.010, rel_tol=1e-15)
    assert d["reading"] == "dynamic_friction" and "caller supplies" in d["sources"]["rolling_friction"]
    r = p.parameters("table5", "rolling_resistance")
    assert (r["friction_static"], r["friction_dynamic"], r["rolling_friction"]) == (0.56, 0.56, 0.46)
    assert r["reading"] == "rolling_resistance" and "rolling resistance" in r["sources"]["rolling_friction"]
    assert set(d) == set(r) == {"kind", "friction_static", "friction_dynamic", "rolling_model", "rolling_friction",
                                "restitution", "adhesion", "adhesive_distance_m", "reading", "interaction",
                                "sources", "conflicts"}
    assert d["kind"] == "seed" and d["rolling_model"] is None and d["interaction"] is None
    assert any("conflict 1:" in c for c in d["conflicts"])
    hc = M.load_pair("canga", "hematite_friable", CARDS).parameters("table6", "rolling_resistance")
    assert (hc["friction_dynamic"], hc["rolling_friction"]) == (3.78, 2.88)
    with pytest.raises(M.MaterialCardError, match=r"dynamic_column_as = None; allowed: .*the caller chooses"):
        p.parameters("table5")            # no default: the caller must choose the reading
    with pytest.raises(M.MaterialCardError, match=r"dynamic_column_as = 'mu_d'; allowed: \['dynamic_friction'"):
        p.parameters("table5", "mu_d")
    with pytest.raises(M.MaterialCardError, match=r"'sets.table7'.*allowed: \['table5', 'table6'\]"):
        p.parameters("table7", "dynamic_friction")


def test_canga_steel_has_no_seed_value():
    p = M.load_pair("steel", "canga", CARDS)
    assert p.sets == {} and "Table 6" in p.missing
    for reading in M.DYNAMIC_COLUMN_READINGS:
        with pytest.raises(M.NoSeedValueError, match="no seed value for canga–steel; give one explicitly"):
            p.parameters("table6", reading)


def test_hematite_jp_and_thick_canga_refuse_to_be_simulated():
    jp = M.load_material("hematite_jp", CARDS)
    assert not jp.simulatable and jp.density_kg_m3 is None and jp.psd is None
    assert jp.chemistry["mass_percent"]["Fe"] == 66.99

    class Recorder:
        def add_material(self, *a, **k):
            raise AssertionError("must not be reached")
    for call in (jp.require_simulatable, jp.scene_material, lambda: jp.shear_modulus_Pa,
                 lambda: M.add_to_scene(Recorder(), jp)):
        with pytest.raises(M.MaterialNotSimulatableError, match=r"hematite_jp\.toml.*'(density_kg_m3|young_modulus_Pa)' "
                                                                r"missing \(seed Table 2 has no Hematite JP column\)"):
            call()
    with pytest.raises(M.MaterialNotSimulatableError, match="canga_thick.toml.*young_modulus_Pa"):
        M.load_material("canga_thick", CARDS).scene_material()


def test_shear_modulus_and_scene_material():
    hf = M.load_material("hematite_friable", CARDS)
    assert math.isclose(hf.shear_modulus_Pa, 0.24e9 / 2.6, rel_tol=1e-15)
    assert hf.scene_material() == {"density": 2600.0, "young_modulus": 0.24e9, "poisson_ratio": 0.3}

    class Recorder:
        def add_material(self, name, **k):
            self.got = (name, k)
            return 7
    rec = Recorder()
    assert M.add_to_scene(rec, "steel") == 7 and rec.got == ("steel", M.load_material("steel").scene_material())
    blend = M.load_material("blend_hematite40_canga60", CARDS)
    blend.require_simulatable()          # every component card is simulatable
    with pytest.raises(M.MaterialNotSimulatableError, match="is a blend.*'hematite_friable', 'canga'"):
        blend.scene_material()


def test_unknown_names_are_reported_with_what_exists():
    with pytest.raises(M.MaterialCardError, match=r"no material card 'hematite'; known: \["):
        M.load_material("hematite", CARDS)
    with pytest.raises(M.MaterialCardError, match=r"no pair card for canga_thick–steel; known pairs"):
        M.load_pair("canga_thick", "steel", CARDS)


def test_materials_dir_env_is_a_fallback_before_the_built_in_cards(tmp_path):
    # the folder named by YADEEXT_MATERIALS_DIR is searched first, the built-in cards after it: it holds
    # only the cards it changes (here steel), not every other card
    shutil.copy(CARDS / "steel.toml", tmp_path / "steel.toml")
    code = ("from yadeext import materials as m; print(m.MATERIALS_DIR); print(m.list_materials(m.MATERIALS_DIR)); "
            "print(m.load_material('steel').path); print(m.load_material('canga').path)")
    env = dict(os.environ, YADEEXT_MATERIALS_DIR=str(tmp_path), PYTHONPATH=str(PYDIR))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split("\n")[:4] == [str(tmp_path), "['steel']", str(tmp_path / "steel.toml"),
                                          str(CARDS / "canga.toml")]


# ---------------------------------------------------------------- bad cards

def _card_copy(tmp_path, rel, old, new, rename=None):
    """Copy the card tree to tmp_path with one textual edit in `rel`; returns the edited file."""
    dst = tmp_path / "materials"
    shutil.copytree(CARDS, dst)
    f = dst / rel
    text = f.read_text(encoding="utf-8")
    assert old in text, f"test edit target {old!r} not in {rel}"
    f.write_text(text.replace(old, new, 1), encoding="utf-8")
    if rename:
        f = f.rename(f.with_name(rename))
    return f


BAD_MATERIALS = [
    ("wrong type", "hematite_friable.toml", "value = 2600.0", 'value = "2600"',
     "density_kg_m3.value", r"must be a finite real number in \(100, 30000\], got '2600'"),
    ("bool is not a number", "steel.toml", "value = 0.3", "value = true",
     "poisson_ratio.value", r"\[0, 0.5\)"),
    ("nu out of range", "canga.toml", "value = 0.27", "value = 0.5",
     "poisson_ratio.value", r"must be in \[0, 0.5\), got 0.5"),
    ("density out of range", "steel.toml", "value = 7850.0", "value = 78500.0",
     "density_kg_m3.value", r"must be in \(100, 30000\]"),
    ("E out of range", "steel.toml", "value = 100.0e9", "value = 100.0e13",
     "young_modulus_Pa.value", r"must be in \(100000, 1e\+13\]"),
    ("decreasing passing", "hematite_friable.toml", "[2.0, 16.0, 50.0, 84.0", "[2.0, 16.0, 50.0, 44.0",
     r"psd.passing_percent\[3\]", "must be non-decreasing with size"),
    ("passing above 100", "canga.toml", "[40.0, 72.0, 100.0]", "[40.0, 72.0, 101.0]",
     r"psd.passing_percent\[2\]", r"must be in \[0, 100\]"),
    ("passing not reaching 100", "canga.toml", "[40.0, 72.0, 100.0]", "[40.0, 72.0, 99.0]",
     r"psd.passing_percent\[2\]", "must reach 100 at the largest size"),
    ("sizes as printed (descending)", "canga_thick.toml", "[20.0, 40.0, 50.0]", "[50.0, 40.0, 20.0]",
     r"psd.sizes_mm\[1\]", "strictly increasing"),
    ("zero size", "canga_thick.toml", "[20.0, 40.0, 50.0]", "[0.0, 40.0, 50.0]",
     r"psd.sizes_mm\[0\]", r"must be in \(0, inf\)"),
    ("unknown key", "hematite_friable.toml", "[density_kg_m3]", "[densty_kg_m3]",
     "densty_kg_m3", "unknown key"),
    ("unknown key in a quantity", "steel.toml", 'source = "seed Table 2 (100.0 GPa)"',
     'source = "seed Table 2 (100.0 GPa)"\nunit = "Pa"', "young_modulus_Pa.unit", "unknown key"),
    ("unknown analyte", "canga.toml", "Fe = 48.78", "FE = 48.78",
     "chemistry.values.FE", "unknown analyte"),
    ("missing source", "steel.toml", 'source = "seed Table 2, column \'Steel (Baunday)\'"', "",
     "density_kg_m3.source", "required key missing"),
    ("missing and given", "hematite_jp.toml", 'psd = "seed Tables 3 and 4 have no Hematite JP column"\n',
     'psd = "x"\n[density_kg_m3]\nvalue = 2600.0\nsource = "seed Table 2"\n',
     "density_kg_m3", r"also listed in \[missing\]"),
    ("bad conflict string", "hematite_friable.toml", '["conflict 6: measured', '["c6: measured',
     r"density_kg_m3.conflicts\[0\]", "conflict N: <what>"),
    ("name differs from file", "steel.toml", 'name = "steel"', 'name = "steel_s355"',
     "name", "must equal the file name 'steel'"),
    ("wrong kind", "steel.toml", 'kind = "material"', 'kind = "wall"', "kind", "allowed: 'material', 'blend'"),
    ("blend fractions not summing to 1", "blend_hematite40_canga60.toml", "value = 0.6,", "value = 0.5,",
     "components.mass_fraction", r"sum to 0.9; allowed: 1 within 1e-09"),
    ("blend fraction out of range", "blend_hematite40_canga60.toml", "value = 0.6,", "value = 1.6,",
     "components.canga.mass_fraction.value", r"must be in \(0, 1\]"),
    ("blend component without a card", "blend_hematite40_canga60.toml", 'material = "canga"',
     'material = "canga_fine"', r"components\[1\].material", "no material card"),
    ("blend with its own density", "blend_hematite40_canga60.toml", "[[components]]",
     '[density_kg_m3]\nvalue = 2000.0\nsource = "x"\n\n[[components]]', "density_kg_m3",
     "a blend has no properties of its own"),
]


@pytest.mark.parametrize("case", BAD_MATERIALS, ids=[c[0] for c in BAD_MATERIALS])
def test_bad_material_cards_name_file_field_and_range(tmp_path, case):
    _, rel, old, new, field, msg = case
    f = _card_copy(tmp_path, rel, old, new)
    with pytest.raises(M.MaterialCardError) as ei:
        M.load_material(f)
    text = str(ei.value)
    assert str(f) in text, text
    assert re.search(f"field '{field}'", text), text
    assert re.search(msg, text), text


def test_missing_required_property_is_an_error(tmp_path):
    f = _card_copy(tmp_path, "steel.toml", "[poisson_ratio]\nvalue = 0.3\nsource = \"seed Table 2, row "
                   "'Poisson Modulus'\"\n", "")
    with pytest.raises(M.MaterialCardError, match=re.escape(f"{f}: field 'poisson_ratio': required key missing; "
                                                            "give it, or name it in [missing]")):
        M.load_material(f)


def test_invalid_toml_names_the_file(tmp_path):
    f = _card_copy(tmp_path, "steel.toml", 'name = "steel"', 'name = "steel')
    with pytest.raises(M.MaterialCardError, match=re.escape(f"{f}: not valid TOML")):
        M.load_material(f)


BAD_PAIRS = [
    ("friction above 10", "hematite_friable__steel.toml", "friction_static = { value = 0.56",
     "friction_static = { value = 11.0", "sets.table5.friction_static.value", r"must be in \[0, 10\]"),
    ("negative dynamic column", "canga__canga.toml", "dynamic_column = { value = 0.3",
     "dynamic_column = { value = -0.3", "sets.table6.dynamic_column.value", r"must be in \[0, 10\]"),
    ("zero restitution", "canga__canga.toml", "restitution = { value = 0.3", "restitution = { value = 0.0",
     "sets.table6.restitution.value", r"must be in \(0, 1\]"),
    ("negative adhesive distance", "canga__hematite_friable.toml", "adhesive_distance_mm = { value = 8.0",
     "adhesive_distance_mm = { value = -8.0", "sets.table6.adhesive_distance_mm.value", r"must be in \[0, inf\)"),
    ("unknown key in a set", "canga__canga.toml", "restitution = { value = 0.3",
     "restitution_normal = { value = 0.3", "sets.table6.restitution_normal", "unknown key"),
    ("missing field in a set", "canga__canga.toml", 'restitution = { value = 0.3, source = "seed Table 6" }', "",
     "sets.table6.restitution", "required key missing"),
    ("unsorted materials", "canga__canga.toml", 'materials = ["canga", "canga"]',
     'materials = ["canga", "hematite_friable"]', "name", "must equal 'canga__hematite_friable'"),
    ("no sets and no note", "canga__steel.toml", "missing = ", "note = ", "missing", "required when"),
]


@pytest.mark.parametrize("case", BAD_PAIRS, ids=[c[0] for c in BAD_PAIRS])
def test_bad_pair_cards_name_file_field_and_range(tmp_path, case):
    _, rel, old, new, field, msg = case
    f = _card_copy(tmp_path, Path("pairs") / rel, old, new)
    a, b = f.stem.split("__")
    with pytest.raises(M.MaterialCardError) as ei:
        M.load_pair(a, b, f.parents[1])
    text = str(ei.value)
    assert str(f) in text, text
    assert f"field '{field}'" in text, text
    assert re.search(msg, text), text


def test_dynamic_reading_refused_when_the_column_exceeds_static_friction(tmp_path):
    f = _card_copy(tmp_path, Path("pairs") / "canga__canga.toml", "dynamic_column = { value = 0.3",
                   "dynamic_column = { value = 0.5")
    p = M.load_pair("canga", "canga", f.parents[1])
    with pytest.raises(M.MaterialCardError, match=r"'sets.table6.dynamic_column' = 0.5 exceeds friction_static"):
        p.parameters("table6", "dynamic_friction")
    assert p.parameters("table6", "rolling_resistance")["rolling_friction"] == 0.5
