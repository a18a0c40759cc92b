"""Measured-data CSV (yadeext.measurements): loading, validation, error arithmetic, seed file."""
import math
import os
import pathlib

import pytest

from yadeext.lab.measurements import (Measurement, MeasurementFileError, MeasurementSet,
                                  load_measurements, write_measurements)

ROOT = pathlib.Path(__file__).resolve().parents[2]
SEED = ROOT / "materials" / "measurements" / "seed_carajas.csv"

HEADER = "id,material,test,quantity,value,uncertainty,min,max,source,moisture_pct,note"
GOOD_VALUE = "a,hem,cylinder_lift,angle_of_repose_deg,36.5,1.2,,,lab book p.3,10,first"
GOOD_INTERVAL = "b,hem,drained,angle_of_repose_deg,,,47.07,55.5,seed Fig. 9,,"


def write(tmp_path, *lines, name="m.csv"):
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return p


def rejects(path, *fragments):
    """Load must fail, and the message must name the file and each fragment."""
    with pytest.raises(MeasurementFileError) as ei:
        load_measurements(path)
    msg = str(ei.value)
    assert msg.startswith(f"{path}: "), msg
    for f in fragments:
        assert f in msg, (f, msg)
    return msg


def interval(lo, hi, **kw):
    kw.setdefault("id", "x")
    return Measurement(row=0, material="hem", test="t", quantity="angle_of_repose_deg",
                       value=None, uncertainty=None, lo=lo, hi=hi, source="s", **kw)


def valued(v, u, **kw):
    kw.setdefault("id", "x")
    return Measurement(row=0, material="hem", test="t", quantity="angle_of_repose_deg",
                       value=v, uncertainty=u, lo=None, hi=None, source="s", **kw)


# --------------------------------------------------------------------------- loading

def test_load_basic_rows_and_line_numbers(tmp_path):
    p = write(tmp_path, "# a comment", "#another", HEADER, GOOD_VALUE, GOOD_INTERVAL)
    ms = load_measurements(p)
    assert isinstance(ms, MeasurementSet) and len(ms) == 2
    assert ms.path == str(p)
    assert ms.condition_names == ["moisture_pct"]
    a, b = ms
    assert (a.id, a.row, a.value, a.uncertainty, a.lo, a.hi) == ("a", 4, 36.5, 1.2, None, None)
    assert (b.id, b.row, b.lo, b.hi, b.value) == ("b", 5, 47.07, 55.5, None)
    assert a.note == "first" and b.note == ""
    assert not a.is_interval and b.is_interval
    assert ms[-1] is b and isinstance(ms[0:1], MeasurementSet) and len(ms[0:1]) == 1


def test_columns_in_any_order_and_default_id(tmp_path):
    p = write(tmp_path, "source,max,min,quantity,test,material", "s,2,1,q_any,t,m")
    (m,) = load_measurements(p)
    assert m.id == "row2" and (m.lo, m.hi) == (1.0, 2.0) and m.conditions == {}


def test_quoted_multiline_note_keeps_the_first_line_as_row(tmp_path):
    p = write(tmp_path, HEADER, 'a,hem,t,q,1,0,,,s,,"two\nlines"', "b,hem,t,q,2,0,,,s,,")
    a, b = load_measurements(p)
    assert a.note == "two\nlines" and a.row == 2 and b.row == 4


def test_conditions_parse_float_string_none(tmp_path):
    p = write(tmp_path,
              "id,material,test,quantity,value,uncertainty,min,max,source,moisture_pct,"
              "wall_material,lift_speed_m_s,code,note",
              "a,hem,t,q,1,0,,,s,9.5,steel,5e-2,007,free text",
              "b,hem,t,q,1,0,,,s,, rubber ,-1,nan,",
              "c,hem,t,q,1,0,,,s,12,,+.5,1_000,")
    a, b, c = load_measurements(p)
    assert a.conditions == {"moisture_pct": 9.5, "wall_material": "steel",
                            "lift_speed_m_s": 0.05, "code": 7.0}
    assert b.conditions == {"moisture_pct": None, "wall_material": "rubber",
                            "lift_speed_m_s": -1.0, "code": "nan"}  # nan is not a number here
    assert c.conditions["lift_speed_m_s"] == 0.5 and c.conditions["code"] == "1_000"
    assert "note" not in a.conditions and a.note == "free text"


def test_utf8_bom_and_blank_lines_are_accepted(tmp_path):
    p = tmp_path / "bom.csv"
    p.write_bytes(("\ufeff# c\n\n" + HEADER + "\n" + GOOD_VALUE + "\n\n" + GOOD_INTERVAL + "\n")
                  .encode("utf-8"))
    ms = load_measurements(p)
    assert [m.row for m in ms] == [4, 6]


# --------------------------------------------------------------------------- rejections

def test_rejects_empty_file(tmp_path):
    rejects(write(tmp_path, "# only a comment"), "empty")
    p = tmp_path / "zero.csv"
    p.write_bytes(b"")
    rejects(p, "empty")


def test_rejects_missing_required_columns(tmp_path):
    msg = rejects(write(tmp_path, "id,material,value,uncertainty", "a,hem,1,0"),
                  "column", "missing", "test", "quantity", "source")
    assert "material" not in msg.split("missing")[1]
    rejects(write(tmp_path, "material,test,quantity,source", "m,t,q,s"),
            "value and uncertainty, or min and max")
    rejects(write(tmp_path, "material,test,quantity,source,value", "m,t,q,s,1"), "uncertainty")
    rejects(write(tmp_path, "material,test,quantity,source,min", "m,t,q,s,1"), "max")


def test_rejects_duplicate_and_invalid_column_names(tmp_path):
    rejects(write(tmp_path, HEADER + ",moisture_pct", GOOD_VALUE + ",1"),
            "column 'moisture_pct'", "twice")
    rejects(write(tmp_path, HEADER + ",lift speed", GOOD_VALUE + ",1"),
            "column 'lift speed'", "condition name")
    rejects(write(tmp_path, HEADER + ",2nd", GOOD_VALUE + ",1"), "column '2nd'")
    rejects(write(tmp_path, HEADER + ",", GOOD_VALUE + ",1"), "column 12", "empty column name")


@pytest.mark.parametrize("line, field, fragment", [
    # both forms, neither form, half a form
    ("a,hem,t,angle_of_repose_deg,36,1,30,40,s,,", "value", "both"),
    ("a,hem,t,angle_of_repose_deg,,,,,s,,", "value", "neither"),
    ("a,hem,t,angle_of_repose_deg,36,,,,s,,", "uncertainty", "empty"),
    ("a,hem,t,angle_of_repose_deg,,1,,,s,,", "value", "empty"),
    ("a,hem,t,angle_of_repose_deg,,,30,,s,,", "max", "empty"),
    ("a,hem,t,angle_of_repose_deg,,,,40,s,,", "min", "empty"),
    # numbers
    ("a,hem,t,angle_of_repose_deg,abc,1,,,s,,", "value", "'abc' is not a finite number"),
    ("a,hem,t,angle_of_repose_deg,nan,1,,,s,,", "value", "not a finite number"),
    ("a,hem,t,angle_of_repose_deg,36,inf,,,s,,", "uncertainty", "not a finite number"),
    ("a,hem,t,angle_of_repose_deg,36,1e999,,,s,,", "uncertainty", "not finite"),
    ("a,hem,t,angle_of_repose_deg,\"36,5\",1,,,s,,", "value", "decimal mark"),
    ("a,hem,t,angle_of_repose_deg,,,x,40,s,,", "min", "not a finite number"),
    ("a,hem,t,angle_of_repose_deg,,,30,-inf,s,,", "max", "not a finite number"),
    ("a,hem,t,angle_of_repose_deg,36,-0.1,,,s,,", "uncertainty", ">= 0"),
    ("a,hem,t,angle_of_repose_deg,,,40,30,s,,", "min", "min <= max"),
    # known-quantity ranges
    ("a,hem,t,angle_of_repose_deg,95,1,,,s,,", "value", "[0, 90]"),
    ("a,hem,t,angle_of_repose_deg,,,-1,40,s,,", "min", "[0, 90]"),
    ("a,hem,t,angle_of_repose_deg,,,30,91,s,,", "max", "[0, 90]"),
    ("a,hem,t,bulk_density_kg_m3,0.5,1,,,s,,", "value", "[1, 20000]"),
    ("a,hem,t,mass_flow_kg_s,-2,1,,,s,,", "value", "[0, 1e+06]"),
    # required text
    ("a,,t,angle_of_repose_deg,36,1,,,s,,", "material", "empty"),
    ("a,hem,,angle_of_repose_deg,36,1,,,s,,", "test", "empty"),
    ("a,hem,t,,36,1,,,s,,", "quantity", "empty"),
    ("a,hem,t,angle of repose,36,1,,,s,,", "quantity", "not an identifier"),
    ("a,hem,t,angle_of_repose_deg,36,1,,,  ,,", "source", "empty"),
    # shape of the row
    ("a,hem,t,angle_of_repose_deg,36,1,,,s,", "id", "10 cells, the header has 11"),
    ("a,hem,t,angle_of_repose_deg,36,1,,,s,,,", "id", "12 cells"),
    ("# late comment,hem,t,q,1,0,,,s,,", "id", "above the header"),
])
def test_rejects_bad_rows_naming_file_row_and_field(tmp_path, line, field, fragment):
    p = write(tmp_path, "# comment", HEADER, GOOD_VALUE, line)
    msg = rejects(p, "row 4:", f"field '{field}'", fragment)
    assert msg.count("row ") >= 1


def test_unknown_quantity_has_no_range_check(tmp_path):
    (m,) = load_measurements(write(tmp_path, HEADER, "a,hem,t,shear_cell_kPa,-1e9,0,,,s,,"))
    assert m.value == -1e9 and m.uncertainty == 0.0


def test_rejects_duplicate_ids_including_defaults(tmp_path):
    rejects(write(tmp_path, HEADER, GOOD_VALUE, GOOD_VALUE), "row 3:", "field 'id'",
            "'a' is already used on row 2")
    # an empty id defaults to row<N>, which may collide with an explicit one
    rejects(write(tmp_path, HEADER, "row3,hem,t,q,1,0,,,s,,", ",hem,t,q,1,0,,,s,,"),
            "row 3:", "'row3'")


def test_rejects_non_utf8(tmp_path):
    p = tmp_path / "latin1.csv"
    p.write_bytes((HEADER + "\n" + "a,hem,t,q,1,0,,,G\xf3es,,\n").encode("latin-1"))
    rejects(p, "UTF-8")


def test_missing_file_is_a_measurement_file_error(tmp_path):
    rejects(tmp_path / "nope.csv", "cannot be read")


# --------------------------------------------------------------------------- arithmetic

def test_interval_error_and_criterion():
    m = interval(32.4, 39.6)
    assert (m.centre, m.half_width) == (pytest.approx(36.0), pytest.approx(3.6))
    assert m.error(35.0) == 0.0 and m.relative_error(35.0) == 0.0
    assert m.error(32.4) == 0.0 and m.error(39.6) == 0.0
    assert m.error(41.4) == pytest.approx(1.8)
    assert m.relative_error(41.4) == pytest.approx((41.4 - 39.6) / 39.6)
    assert m.meets_criterion(41.4)                      # 4.5 % above the upper bound
    assert not m.meets_criterion(42.0)                  # 6.1 %
    assert m.error(30.0) == pytest.approx(-2.4)
    assert m.relative_error(30.0) == pytest.approx((30.0 - 32.4) / 32.4)
    assert m.meets_criterion(31.0) and not m.meets_criterion(30.0)   # -4.3 % / -7.4 %
    assert m.meets_criterion(42.0, relative_tolerance=0.07)
    assert not m.meets_criterion(39.7, relative_tolerance=0.0) and m.meets_criterion(39.6, 0.0)


def test_value_error_and_criterion():
    m = valued(40.0, 1.5)
    assert (m.centre, m.half_width) == (40.0, 0.0)
    assert m.error(42.0) == pytest.approx(2.0) and m.error(38.0) == pytest.approx(-2.0)
    assert m.relative_error(38.0) == pytest.approx(-0.05)
    assert m.meets_criterion(41.9) and m.meets_criterion(38.1)
    assert not m.meets_criterion(42.1) and not m.meets_criterion(37.9)


def test_missing_simulation_never_meets_the_criterion():
    for m in (interval(30, 40), valued(40.0, 1.0)):
        assert math.isnan(m.error(None)) and math.isnan(m.relative_error(math.nan))
        assert not m.meets_criterion(None) and not m.meets_criterion(float("nan"))
        with pytest.raises(TypeError):
            m.error("41")
    with pytest.raises(ValueError):
        valued(40.0, 1.0).meets_criterion(40.0, relative_tolerance=-0.1)


def test_zero_reference():
    m = Measurement(id="z", row=0, material="m", test="t", quantity="mass_flow_kg_s", value=0,
                    uncertainty=0, lo=None, hi=None, source="s")
    assert m.relative_error(0.0) == 0.0 and m.relative_error(1.0) == math.inf
    assert not m.meets_criterion(1e-9) and m.meets_criterion(0.0)


def test_measurement_built_in_code_is_checked():
    with pytest.raises(ValueError, match="both"):
        Measurement(id="x", row=0, material="m", test="t", quantity="q", value=1,
                    uncertainty=0, lo=0, hi=2, source="s")
    with pytest.raises(ValueError, match="min <= max"):
        interval(5, 4)
    with pytest.raises(ValueError, match="finite"):
        valued(math.inf, 1)
    with pytest.raises(ValueError, match="non-empty"):
        Measurement(id="x", row=0, material="", test="t", quantity="q", value=1,
                    uncertainty=0, lo=None, hi=None, source="s")
    with pytest.raises(ValueError, match="condition name"):
        valued(1, 1, conditions={"bad name": 1})
    m = valued(40, 1, conditions={"moisture_pct": 10})
    assert isinstance(m.value, float) and m.conditions["moisture_pct"] == 10.0


def test_to_dict():
    d = interval(1, 2, conditions={"w": "steel"}, note="n").to_dict()
    assert d == {"id": "x", "row": 0, "material": "hem", "test": "t",
                 "quantity": "angle_of_repose_deg", "value": None, "uncertainty": None,
                 "lo": 1.0, "hi": 2.0, "source": "s", "conditions": {"w": "steel"}, "note": "n"}


# --------------------------------------------------------------------------- select / rows

def _set(tmp_path):
    return load_measurements(write(
        tmp_path, "id,material,test,quantity,value,uncertainty,min,max,source,moisture_pct,"
                  "wall_material,note",
        "a,hem,cylinder_lift,angle_of_repose_deg,36,1,,,s,9,steel,",
        "b,hem,drained,angle_of_repose_deg,,,47,55,s,12,steel,",
        "c,blend,cylinder_lift,angle_of_repose_deg,40,1,,,s,9,,",
        "d,hem,cylinder_lift,bulk_density_kg_m3,2000,50,,,s,,steel,"))


def test_select(tmp_path):
    ms = _set(tmp_path)
    ids = lambda s: [m.id for m in s]
    assert ids(ms.select(material="hem")) == ["a", "b", "d"]
    assert ids(ms.select(material="hem", test=["cylinder_lift", "drained"],
                         quantity="angle_of_repose_deg")) == ["a", "b"]
    assert ids(ms.select(moisture_pct=9)) == ["a", "c"]
    assert ids(ms.select(moisture_pct=None)) == ["d"]
    assert ids(ms.select(wall_material=("steel",), test="drained")) == ["b"]
    assert ids(ms.select(moisture_pct=lambda v: v is not None and v > 10)) == ["b"]
    assert ids(ms.select(material="none")) == []
    sub = ms.select(material="blend")
    assert sub.path == ms.path and sub.condition_names == ms.condition_names
    with pytest.raises(KeyError, match="moisture"):
        ms.select(moisture=9)      # a typo must not select nothing silently


def test_set_built_in_code(tmp_path):
    ms = MeasurementSet([valued(1, 0, id="a", conditions={"w": "steel"}),
                         interval(1, 2, id="b", conditions={"m": 9})])
    assert ms.path is None and ms.condition_names == ["w", "m"]
    assert [m.id for m in ms.select(m=9)] == ["b"]
    with pytest.raises(ValueError, match="not in condition_names"):
        MeasurementSet(list(ms), condition_names=["w"])
    with pytest.raises(TypeError):
        MeasurementSet([{"id": "a"}])


def test_condition_values_and_to_rows(tmp_path):
    ms = _set(tmp_path)
    assert ms.condition_values("moisture_pct") == [9.0, 12.0, None]
    assert ms.condition_values("wall_material") == ["steel", None]
    with pytest.raises(KeyError):
        ms.condition_values("note")
    rows = ms.to_rows()
    assert list(rows[1]) == ["id", "material", "test", "quantity", "value", "uncertainty",
                             "min", "max", "source", "convention", "moisture_pct", "wall_material", "note"]
    assert rows[1]["min"] == 47.0 and rows[1]["value"] is None and rows[2]["wall_material"] is None


# --------------------------------------------------------------------------- writing

def _same(a, b):
    return {k: v for k, v in a.to_dict().items() if k != "row"} == \
           {k: v for k, v in b.to_dict().items() if k != "row"}


def test_round_trip(tmp_path):
    ms = _set(tmp_path)
    out = tmp_path / "out.csv"
    write_measurements(out, ms, comments=["written by the test", "second line"])
    back = load_measurements(out)
    assert back.condition_names == ms.condition_names
    assert len(back) == len(ms) and all(_same(a, b) for a, b in zip(ms, back))
    assert out.read_text(encoding="utf-8").startswith("# written by the test\n# second line\n")
    # a second write of what was read gives the same bytes
    out2 = tmp_path / "out2.csv"
    write_measurements(out2, back)
    assert out2.read_text(encoding="utf-8") == out.read_text(encoding="utf-8").split("\n", 2)[2]


def test_round_trip_of_awkward_text_and_floats(tmp_path):
    m = [valued(0.1 + 0.2, 1e-17, id="q,1", note='comma, "quote"\nnewline ° é',
                conditions={"moisture_pct": 1 / 3, "label": "yes"}),
         interval(32.4, 39.6, id="i", conditions={})]
    out = tmp_path / "awk.csv"
    write_measurements(out, m)
    back = load_measurements(out)
    assert back.condition_names == ["moisture_pct", "label"]
    assert back[0].value == 0.1 + 0.2 and back[0].conditions["moisture_pct"] == 1 / 3
    assert _same(back[0], m[0]) and back[1].conditions == {"moisture_pct": None, "label": None}


def test_write_refuses_what_would_not_round_trip(tmp_path):
    out = tmp_path / "w.csv"
    with pytest.raises(ValueError, match="not in condition_names"):
        write_measurements(out, [valued(1, 0, conditions={"a": 1})], condition_names=["b"])
    with pytest.raises(ValueError, match="a number"):
        write_measurements(out, [valued(1, 0, conditions={"code": "007"})])
    with pytest.raises(ValueError, match="duplicate id"):
        write_measurements(out, [valued(1, 0), valued(2, 0)])
    with pytest.raises(ValueError, match="blanks"):
        write_measurements(out, [valued(1, 0, note=" padded")])
    with pytest.raises(TypeError):
        write_measurements(out, [{"id": "x"}])
    assert not out.exists()


def test_write_is_atomic(tmp_path, monkeypatch):
    out = tmp_path / "a.csv"
    out.write_text("old", encoding="utf-8")
    write_measurements(out, [valued(1, 0)])
    assert load_measurements(out)[0].value == 1.0
    assert sorted(os.listdir(tmp_path)) == ["a.csv"]      # no temp file left behind

    def boom(src, dst):
        raise OSError("disk full")
    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError):
        write_measurements(out, [valued(2, 0)])
    assert load_measurements(out)[0].value == 1.0          # old file untouched
    assert sorted(os.listdir(tmp_path)) == ["a.csv"]


# --------------------------------------------------------------------------- the seed file

def test_seed_file_loads_with_the_expected_rows():
    ms = load_measurements(SEED)
    got = {m.id: (m.material, m.test, m.lo, m.hi) for m in ms}
    assert got == {
        "hematite_friable_saor_fig7": ("hematite_friable", "cylinder_lift", 32.4, 39.6),
        "blend_saor_fig8": ("blend_hematite40_canga60", "cylinder_lift", 38.7, 43.32),
        "hematite_friable_daor_fig9": ("hematite_friable", "drained", 47.07, 55.5),
        "field_piles_chute_fig13": ("carajas_ore_field", "field_pile", 32.0, 60.0),
        "field_piles_fig14": ("carajas_ore_field", "field_pile", 38.0, 62.0),
        "field_piles_fig15": ("carajas_ore_field", "field_pile", 32.0, 62.0),
        "literature_goes_filho_2008": ("iron_ore", "literature", 30.0, 50.0),
        "literature_carajas_38_70": ("carajas_ore", "literature", 38.0, 70.0),
        "seed_abstract_32_70": ("blend_hematite40_canga60", "seed_summary", 32.0, 70.0),
    }
    assert ms.condition_names == ["moisture_pct", "label_ambiguous", "wall_material"]
    for m in ms:
        assert m.quantity == "angle_of_repose_deg" and m.is_interval and m.value is None
        assert m.source.startswith("seed ") and m.note


def test_seed_rows_carry_their_caveats():
    ms = load_measurements(SEED)
    by = {m.id: m for m in ms}
    lab = ms.select(test=["cylinder_lift", "drained"])
    assert len(lab) == 3
    for m in lab:
        assert "Fig. " in m.source and "simulat" in m.note and "stand-in" in m.note
        assert m.conditions["moisture_pct"] == 10.5 and "9-12 %" in m.note
        assert m.conditions["wall_material"] == "steel"
    d = by["hematite_friable_daor_fig9"]
    assert d.conditions["label_ambiguous"] == "yes"
    assert "conflict 4" in d.note and "box slid method" in d.note and "Blended" in d.note
    assert ms.select(label_ambiguous="yes")[0] is d and len(ms.select(label_ambiguous="no")) == 8
    for m in ms.select(test="field_pile"):
        assert m.conditions["moisture_pct"] is None and m.conditions["wall_material"] is None
        assert "§3.1.3" in m.source and "Vale, 2022" in m.source
    # the 5 % criterion against the Fig. 7 range (4.5 % above 39.6 passes, 6.1 % fails)
    f7 = by["hematite_friable_saor_fig7"]
    assert f7.meets_criterion(41.4) and not f7.meets_criterion(42.0)


def test_seed_file_round_trips(tmp_path):
    ms = load_measurements(SEED)
    out = tmp_path / "seed_copy.csv"
    write_measurements(out, ms)
    back = load_measurements(out)
    assert all(_same(a, b) for a, b in zip(ms, back)) and len(back) == len(ms)


def test_convention_is_a_reserved_column_never_a_condition(tmp_path):
    p = tmp_path / "m.csv"
    p.write_text("id,material,test,quantity,value,uncertainty,source,convention,lot\n"
                 "a,hematite_friable,cylinder_lift,angle_of_repose_deg,40,1,lab,height_base,L1\n"
                 "b,hematite_friable,cylinder_lift,angle_of_repose_deg,41,1,lab,unknown,L2\n"
                 "c,hematite_friable,cylinder_lift,angle_of_repose_deg,42,1,lab,,L1\n")
    ms = load_measurements(p)
    assert ms.condition_names == ["lot"]          # the loop sees conditions only
    assert [m.convention for m in ms] == ["height_base", "unknown", None]
    out = tmp_path / "back.csv"
    write_measurements(out, ms)
    assert [m.convention for m in load_measurements(out)] == ["height_base", "unknown", None]
    p.write_text("id,material,test,quantity,value,uncertainty,source,convention\n"
                 "a,hematite_friable,cylinder_lift,angle_of_repose_deg,40,1,lab,by_eye\n")
    with pytest.raises(MeasurementFileError, match=r"row 2: field 'convention': 'by_eye' is not one of"):
        load_measurements(p)
    p.write_text("id,material,test,quantity,value,uncertainty,source,convention\n"
                 "a,hematite_friable,cylinder_lift,bulk_density_kg_m3,2000,10,lab,pooled\n")
    with pytest.raises(MeasurementFileError, match="only an angle row takes a convention"):
        load_measurements(p)
