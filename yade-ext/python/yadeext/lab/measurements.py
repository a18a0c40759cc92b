"""Measured reference data (repose angles, bulk densities, ...) from a CSV file.

One row is one measured quantity of one material in one test, with its conditions. The schema, the
5 % criterion and the seed rows are described in ``docs/measurements.md``; the seed's rows are in
``materials/measurements/seed_carajas.csv``.

```python
from yadeext.measurements import load_measurements
ms = load_measurements("materials/measurements/seed_carajas.csv")
ref = ms.select(material="hematite_friable", test="cylinder_lift",
                quantity="angle_of_repose_deg")[0]
ref.relative_error(41.4), ref.meets_criterion(41.4)      # (0.0454..., True)
```

Plain ``csv`` module on purpose: the file is small, hand-edited, and every cell must be checked
with its line number, which a data-frame reader would hide.
"""
from __future__ import annotations

import csv
import io
import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field

from yadeext.lab.angle import CONVENTIONS
from yadeext.util import Fields, write_text_atomic

__all__ = ["MeasurementFileError", "Measurement", "MeasurementSet", "load_measurements",
           "write_measurements", "KNOWN_QUANTITIES"]

# Columns with a fixed meaning. Every other column is a condition. ``convention`` (optional) says how
# a row's angle was read (yadeext.angle.CONVENTIONS, or "unknown"): a reserved column, never a
# condition, so the loop never flags it.
FIXED_COLUMNS = ("id", "material", "test", "quantity", "value", "uncertainty", "min", "max",
                 "source", "convention", "note")
# what a row's convention may say; empty: the test file's [measure] convention
ROW_CONVENTIONS = CONVENTIONS + ("unknown",)
_ALWAYS_REQUIRED = ("material", "test", "quantity", "source")

# Range checks for the quantities whose physical range is known; the unit is in the name.
# Unknown quantities are accepted unchecked, so a lab can add its own without editing this module.
KNOWN_QUANTITIES = {
    "angle_of_repose_deg": (0.0, 90.0),
    "bulk_density_kg_m3": (1.0, 20000.0),
    "mass_flow_kg_s": (0.0, 1e6),
}

_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
# A decimal number as written in a CSV. Stricter than float(): float() also takes "nan", "inf"
# and "1_000", none of which should pass as a measured number (nor turn a condition into a float).
_NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?\Z")


class MeasurementFileError(ValueError):
    """A measurement file that cannot be used as it is; the message names file, row and field."""


def _convention_problem(quantity, convention):
    if convention is None:
        return None
    if convention not in ROW_CONVENTIONS:
        return "%r is not one of %s (empty: the test file's convention)" % (convention, ", ".join(ROW_CONVENTIONS))
    if not quantity.startswith("angle"):
        return "only an angle row takes a convention (this row is %s)" % quantity
    return None


def _fmt(x: float) -> str:
    return f"{x:g}"


def _finite_number(x, what: str) -> float:
    """float(x) for a real finite number; ValueError otherwise (bool is not a number here)."""
    return Fields("", arguments=True).number(what, x)


def _field_problems(quantity, value, uncertainty, lo, hi):
    """(field, message) pairs for the numeric part of a row; empty when it is consistent.

    Shared by the file loader (which adds file and row) and Measurement itself, so a measurement
    built in code obeys the same rules as one read from a file."""
    has_value = value is not None or uncertainty is not None
    has_interval = lo is not None or hi is not None
    if has_value and has_interval:
        return [("value", "the row gives both value/uncertainty and min/max; give exactly one "
                          "of the two forms")]
    if not has_value and not has_interval:
        return [("value", "the row gives neither value/uncertainty nor min/max; give exactly "
                          "one of the two forms")]
    problems = []
    rng = KNOWN_QUANTITIES.get(quantity)

    def in_range(name, v):
        if rng is not None and not rng[0] <= v <= rng[1]:
            problems.append((name, f"{_fmt(v)} is outside the range [{_fmt(rng[0])}, "
                                   f"{_fmt(rng[1])}] of quantity '{quantity}'"))

    if has_value:
        if value is None:
            problems.append(("value", "empty; an uncertainty needs a value"))
        if uncertainty is None:
            problems.append(("uncertainty", "empty; a value needs its 1-sigma standard "
                                            "uncertainty (>= 0)"))
        if value is not None:
            in_range("value", value)
        if uncertainty is not None and uncertainty < 0:
            problems.append(("uncertainty", f"{_fmt(uncertainty)} is negative; a 1-sigma "
                                            "uncertainty must be >= 0"))
    else:
        if lo is None:
            problems.append(("min", "empty; an interval needs both min and max"))
        if hi is None:
            problems.append(("max", "empty; an interval needs both min and max"))
        if lo is not None:
            in_range("min", lo)
        if hi is not None:
            in_range("max", hi)
        if lo is not None and hi is not None and lo > hi:
            problems.append(("min", f"min {_fmt(lo)} is greater than max {_fmt(hi)}; "
                                    "need min <= max"))
    return problems


@dataclass(frozen=True)
class Measurement:
    """One measured quantity: either ``value`` +- ``uncertainty`` (1 sigma) or the interval
    [``lo``, ``hi``]. ``row`` is the line in the file it came from (0 when built in code)."""
    id: str
    row: int
    material: str
    test: str
    quantity: str
    value: float | None
    uncertainty: float | None
    lo: float | None
    hi: float | None
    source: str
    conditions: dict = field(default_factory=dict)
    note: str = ""
    convention: str | None = None

    def __post_init__(self):
        # Normalise numbers to float so a row built from ints compares and writes like one read
        # back from a file; a frozen dataclass needs object.__setattr__ for that.
        for name in ("value", "uncertainty", "lo", "hi"):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, _finite_number(v, f"measurement {self.id!r}: {name}"))
        for name in ("id", "material", "test", "quantity", "source"):
            v = getattr(self, name)
            if not isinstance(v, str) or not v.strip():
                raise ValueError(f"measurement {self.id!r}: {name} must be a non-empty string")
        if not _IDENTIFIER.match(self.quantity):
            raise ValueError(f"measurement {self.id!r}: quantity {self.quantity!r} is not an "
                             "identifier ([A-Za-z_][A-Za-z0-9_]*)")
        if not isinstance(self.note, str):
            raise ValueError(f"measurement {self.id!r}: note must be a string")
        problem = _convention_problem(self.quantity, self.convention)
        if problem:
            raise ValueError(f"measurement {self.id!r}: field 'convention': {problem}")
        conds = dict(self.conditions)  # a private copy: the caller's dict may change later
        for k, v in conds.items():
            if not isinstance(k, str) or not _IDENTIFIER.match(k) or k in FIXED_COLUMNS:
                raise ValueError(f"measurement {self.id!r}: condition name {k!r} must be an "
                                 f"identifier and not one of {', '.join(FIXED_COLUMNS)}")
            if v is not None and not isinstance(v, str):
                conds[k] = _finite_number(v, f"measurement {self.id!r}: condition {k!r}")
        object.__setattr__(self, "conditions", conds)
        problems = _field_problems(self.quantity, self.value, self.uncertainty, self.lo, self.hi)
        if problems:
            name, msg = problems[0]
            raise ValueError(f"measurement {self.id!r}: field '{name}': {msg}")

    @property
    def is_interval(self) -> bool:
        return self.lo is not None

    @property
    def centre(self) -> float:
        return (self.lo + self.hi) / 2.0 if self.is_interval else self.value

    @property
    def half_width(self) -> float:
        return (self.hi - self.lo) / 2.0 if self.is_interval else 0.0

    def _error_and_reference(self, simulated):
        """(signed error, reference it is relative to); NaN error for a missing simulation."""
        if simulated is None:
            return math.nan, math.nan
        if isinstance(simulated, (str, bytes)):
            raise TypeError(f"simulated must be a number, got {simulated!r}")
        s = float(simulated)
        if math.isnan(s):
            return math.nan, math.nan
        if not self.is_interval:
            return s - self.value, self.value
        # An interval says only that the truth lies inside, so inside costs nothing; outside, the
        # distance counts from the bound that was crossed.
        if s > self.hi:
            return s - self.hi, self.hi
        if s < self.lo:
            return s - self.lo, self.lo
        return 0.0, self.lo

    def error(self, simulated) -> float:
        """Signed simulated - reference: value rows simulated - value; intervals 0 inside
        [lo, hi], simulated - hi above, simulated - lo below. NaN for None/NaN."""
        return self._error_and_reference(simulated)[0]

    def relative_error(self, simulated) -> float:
        """error / |reference|, reference = value or the crossed bound; 0 inside an interval.
        A reference of 0 with a non-zero error gives +-inf; NaN for None/NaN."""
        err, ref = self._error_and_reference(simulated)
        if math.isnan(err) or err == 0.0:
            return err
        if ref == 0.0:
            return math.copysign(math.inf, err)
        return err / abs(ref)

    def meets_criterion(self, simulated, relative_tolerance: float = 0.05) -> bool:
        """|relative_error| <= relative_tolerance: the seed's "differences below 5 %" (§3.1).
        For an interval: within [lo, hi] widened by the tolerance times the nearest bound.
        None/NaN simulated gives False."""
        tol = _finite_number(relative_tolerance, "relative_tolerance")
        if tol < 0:
            raise ValueError(f"relative_tolerance must be >= 0, got {tol!r}")
        rel = self.relative_error(simulated)
        return not math.isnan(rel) and abs(rel) <= tol

    def to_dict(self) -> dict:
        """All fields (conditions nested, lo/hi under their attribute names), JSON-ready."""
        return {"id": self.id, "row": self.row, "material": self.material, "test": self.test,
                "quantity": self.quantity, "value": self.value, "uncertainty": self.uncertainty,
                "lo": self.lo, "hi": self.hi, "source": self.source,
                "conditions": dict(self.conditions), "note": self.note}


class MeasurementSet(Sequence):
    """An ordered sequence of Measurement, plus the file it came from (``path``, None when built
    in code) and its condition columns (``condition_names``, in file column order)."""

    def __init__(self, measurements=(), path=None, condition_names=None):
        self._items = tuple(measurements)
        for m in self._items:
            if not isinstance(m, Measurement):
                raise TypeError(f"MeasurementSet holds Measurement objects, got {type(m).__name__}")
        self.path = path
        if condition_names is None:
            condition_names = _union_condition_names(self._items)
        self.condition_names = list(condition_names)
        extra = [c for c in _union_condition_names(self._items) if c not in self.condition_names]
        if extra:  # to_rows() and write_measurements() would otherwise drop them
            raise ValueError(f"condition(s) {extra} of the measurements are not in "
                             f"condition_names {self.condition_names}")

    def __len__(self):
        return len(self._items)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return MeasurementSet(self._items[i], self.path, self.condition_names)
        return self._items[i]

    def __repr__(self):
        return (f"MeasurementSet({len(self)} measurements, path={self.path!r}, "
                f"conditions={self.condition_names!r})")

    def _check_name(self, name):
        if name not in _SELECTABLE_FIELDS and name not in self.condition_names:
            # A typo in a filter would otherwise select nothing, silently.
            raise KeyError(f"{name!r} is neither a field ({', '.join(_SELECTABLE_FIELDS)}) nor "
                           f"a condition of this set ({', '.join(self.condition_names) or 'none'})")

    def select(self, **filters) -> "MeasurementSet":
        """The measurements matching every filter. A filter is a value, a list/tuple/set of
        allowed values, or a callable taking the cell's value. Keys: id, material, test,
        quantity, source, or a condition name (a missing condition is None)."""
        for name in filters:
            self._check_name(name)

        def matches(m):
            for name, want in filters.items():
                have = getattr(m, name) if name in _SELECTABLE_FIELDS else m.conditions.get(name)
                if callable(want):
                    if not want(have):
                        return False
                elif isinstance(want, (list, tuple, set, frozenset)):
                    if have not in want:
                        return False
                elif have != want:
                    return False
            return True
        return MeasurementSet([m for m in self._items if matches(m)], self.path,
                              self.condition_names)

    def condition_values(self, name) -> list:
        """The distinct values of condition ``name``, in first-seen row order (None included
        when some row does not give it)."""
        if name not in self.condition_names:
            raise KeyError(f"{name!r} is not a condition of this set "
                           f"({', '.join(self.condition_names) or 'none'})")
        out = []
        for m in self._items:
            v = m.conditions.get(name)
            if v not in out:
                out.append(v)
        return out

    def to_rows(self) -> list:
        """Flat dicts with the file's column names (min/max, one key per condition), for CSV or
        JSON reports. The file line number is left out so it cannot clash with a condition."""
        rows = []
        for m in self._items:
            r = {"id": m.id, "material": m.material, "test": m.test, "quantity": m.quantity,
                 "value": m.value, "uncertainty": m.uncertainty, "min": m.lo, "max": m.hi,
                 "source": m.source, "convention": m.convention}
            for c in self.condition_names:
                r[c] = m.conditions.get(c)
            r["note"] = m.note
            rows.append(r)
        return rows


_SELECTABLE_FIELDS = ("id", "material", "test", "quantity", "source")


def _union_condition_names(measurements):
    names = []
    for m in measurements:
        for k in m.conditions:
            if k not in names:
                names.append(k)
    return names


# --------------------------------------------------------------------------- loading

def load_measurements(path) -> MeasurementSet:
    """Read and check a measurement CSV; raises MeasurementFileError on the first problem."""
    fname = os.fspath(path)
    try:
        with open(fname, "rb") as fh:
            raw = fh.read()
    except OSError as e:
        raise MeasurementFileError(f"{fname}: cannot be read: {e.strerror or e}") from e
    try:
        text = raw.decode("utf-8-sig")  # -sig: a spreadsheet's byte-order mark is not a column
    except UnicodeDecodeError as e:
        raise MeasurementFileError(f"{fname}: not UTF-8 (byte {e.start}): save it as UTF-8") from e

    lines = text.splitlines(keepends=True)
    # '#' comment lines and blank lines above the header; their count shifts the row numbers.
    skip = 0
    while skip < len(lines) and (not lines[skip].strip() or lines[skip].lstrip().startswith("#")):
        skip += 1
    if skip == len(lines):
        raise MeasurementFileError(f"{fname}: column header: the file is empty (no header row)")

    reader = csv.reader(io.StringIO("".join(lines[skip:])))
    try:
        header = next(reader)
    except csv.Error as e:
        raise MeasurementFileError(f"{fname}: row {skip + 1}: header: {e}") from e
    header_row = skip + reader.line_num
    columns = [h.strip() for h in header]
    index = _check_header(fname, columns, header_row)
    conditions = [c for c in columns if c not in FIXED_COLUMNS]

    items, ids = [], {}
    prev = reader.line_num
    while True:
        try:
            cells = next(reader)
        except StopIteration:
            break
        except csv.Error as e:
            raise MeasurementFileError(f"{fname}: row {skip + reader.line_num}: {e}") from e
        row = skip + prev + 1  # first line of this record (a quoted note may span lines)
        prev = reader.line_num
        if not cells or (len(cells) == 1 and not cells[0].strip()):
            continue  # a blank line holds no data
        if cells[0].lstrip().startswith("#"):
            raise MeasurementFileError(f"{fname}: row {row}: field '{columns[0]}': '#' comment "
                                       "lines are allowed only above the header")
        if len(cells) != len(columns):
            raise MeasurementFileError(f"{fname}: row {row}: field '{columns[0]}': the row has "
                                       f"{len(cells)} cells, the header has {len(columns)}")
        m = _parse_row(fname, row, columns, index, conditions, [c.strip() for c in cells])
        if m.id in ids:
            raise MeasurementFileError(f"{fname}: row {row}: field 'id': id '{m.id}' is already "
                                       f"used on row {ids[m.id]}; ids must be unique")
        ids[m.id] = row
        items.append(m)
    return MeasurementSet(items, path=fname, condition_names=conditions)


def _check_header(fname, columns, row):
    """Column name -> index; MeasurementFileError for duplicates, bad names, missing columns."""
    index = {}
    for i, c in enumerate(columns):
        if not c:
            raise MeasurementFileError(f"{fname}: column {i + 1}: empty column name (row {row})")
        if c in index:
            raise MeasurementFileError(f"{fname}: column '{c}': appears twice (columns "
                                       f"{index[c] + 1} and {i + 1}); column names must be unique")
        if c not in FIXED_COLUMNS and not _IDENTIFIER.match(c):
            raise MeasurementFileError(f"{fname}: column '{c}': not a valid condition name; "
                                       "use [A-Za-z_][A-Za-z0-9_]* (letters, digits, '_')")
        index[c] = i
    missing = [c for c in _ALWAYS_REQUIRED if c not in index]
    value_form = [c for c in ("value", "uncertainty") if c not in index]
    interval_form = [c for c in ("min", "max") if c not in index]
    if value_form and interval_form:
        # Neither form is complete: name what the started form(s) lack, or both forms.
        if len(value_form) == 2 and len(interval_form) == 2:
            missing.append("value and uncertainty, or min and max")
        else:
            lacks = []
            if len(value_form) == 1:
                lacks.append(f"{value_form[0]} (to go with "
                             f"{'value' if value_form[0] == 'uncertainty' else 'uncertainty'})")
            if len(interval_form) == 1:
                lacks.append(f"{interval_form[0]} (to go with "
                             f"{'min' if interval_form[0] == 'max' else 'max'})")
            missing.append(lacks[0] if len(lacks) == 1 else "either " + " or ".join(lacks))
    if missing:
        raise MeasurementFileError(f"{fname}: column: missing required column(s): "
                                   f"{', '.join(missing)}")
    return index


def _parse_number(fname, row, col, cell):
    if cell == "":
        return None
    if not _NUMBER.match(cell):
        raise MeasurementFileError(f"{fname}: row {row}: field '{col}': '{cell}' is not a finite "
                                   "number (use '.' as the decimal mark; nan/inf are not allowed)")
    v = float(cell)
    if not math.isfinite(v):  # e.g. 1e999
        raise MeasurementFileError(f"{fname}: row {row}: field '{col}': '{cell}' is not finite")
    return v


def _parse_condition(cell):
    """Empty -> None (not given); a decimal number -> float; anything else stays a string."""
    if cell == "":
        return None
    if _NUMBER.match(cell):
        v = float(cell)
        if math.isfinite(v):
            return v
    return cell


def _parse_row(fname, row, columns, index, conditions, cells):
    def cell(name):
        return cells[index[name]] if name in index else ""

    for name in _ALWAYS_REQUIRED:
        if not cell(name):
            raise MeasurementFileError(f"{fname}: row {row}: field '{name}': empty; a non-empty "
                                       "text is required")
    quantity = cell("quantity")
    if not _IDENTIFIER.match(quantity):
        raise MeasurementFileError(f"{fname}: row {row}: field 'quantity': '{quantity}' is not an "
                                   "identifier ([A-Za-z_][A-Za-z0-9_]*, unit in the name, e.g. "
                                   "angle_of_repose_deg)")
    nums = {name: _parse_number(fname, row, name, cell(name))
            for name in ("value", "uncertainty", "min", "max")}
    problems = _field_problems(quantity, nums["value"], nums["uncertainty"], nums["min"],
                               nums["max"])
    if problems:
        name, msg = problems[0]
        raise MeasurementFileError(f"{fname}: row {row}: field '{name}': {msg}")
    convention = cell("convention") or None
    problem = _convention_problem(quantity, convention)
    if problem:
        raise MeasurementFileError(f"{fname}: row {row}: field 'convention': {problem}")
    return Measurement(
        id=cell("id") or f"row{row}", row=row, material=cell("material"), test=cell("test"),
        quantity=quantity, value=nums["value"], uncertainty=nums["uncertainty"],
        lo=nums["min"], hi=nums["max"], source=cell("source"),
        conditions={c: _parse_condition(cells[index[c]]) for c in conditions},
        note=cell("note"), convention=convention)


# --------------------------------------------------------------------------- writing

def _cell_text(x) -> str:
    if x is None:
        return ""
    if isinstance(x, float):
        return repr(x)  # shortest text that reads back as the same float
    return x


def write_measurements(path, measurements, condition_names=None, comments=()):
    """Write ``measurements`` to ``path`` (atomically: temp file + os.replace) in the format
    load_measurements reads back unchanged (except ``row``, the new line numbers).

    condition_names: the condition columns, in order; default the set's own, or the union over
    the rows. A row with a condition not listed is an error (it would be dropped).
    comments: lines written as '# ...' above the header."""
    ms = list(measurements)
    for m in ms:
        if not isinstance(m, Measurement):
            raise TypeError(f"write_measurements takes Measurement objects, got {type(m).__name__}")
    if condition_names is None:
        condition_names = (measurements.condition_names if isinstance(measurements, MeasurementSet)
                           else _union_condition_names(ms))
    condition_names = list(condition_names)
    if len(set(condition_names)) != len(condition_names):
        raise ValueError(f"condition_names has duplicates: {condition_names}")
    for c in condition_names:
        if not isinstance(c, str) or not _IDENTIFIER.match(c) or c in FIXED_COLUMNS:
            raise ValueError(f"condition name {c!r} must be an identifier and not one of "
                             f"{', '.join(FIXED_COLUMNS)}")
    ids = set()
    for m in ms:
        if m.id in ids:
            raise ValueError(f"duplicate id {m.id!r}; ids must be unique")
        ids.add(m.id)
        extra = [k for k in m.conditions if k not in condition_names]
        if extra:
            raise ValueError(f"measurement {m.id!r}: condition(s) {extra} are not in "
                             f"condition_names {condition_names}")
        # Text that the loader would change (strip, empty -> None, number -> float) would not
        # round-trip, so it is refused here rather than altered on the next load.
        texts = {"id": m.id, "material": m.material, "test": m.test, "source": m.source,
                 "note": m.note}
        texts.update({k: v for k, v in m.conditions.items() if isinstance(v, str)})
        for k, v in texts.items():
            if v != v.strip():
                raise ValueError(f"measurement {m.id!r}: {k} {v!r} has leading/trailing blanks, "
                                 "which the loader strips")
            if k in m.conditions and (v == "" or _parse_condition(v) != v):
                raise ValueError(f"measurement {m.id!r}: condition {k} = {v!r} would read back "
                                 "as " + ("None" if v == "" else "a number"))
        if m.id.startswith("#"):
            raise ValueError(f"measurement {m.id!r}: an id starting with '#' would read as a comment")

    columns = list(FIXED_COLUMNS[:-1]) + condition_names + ["note"]
    buf = io.StringIO()
    for line in comments:
        for part in str(line).splitlines() or [""]:
            buf.write(f"# {part}\n" if part else "#\n")
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for m in ms:
        w.writerow([m.id, m.material, m.test, m.quantity] +
                   [_cell_text(x) for x in (m.value, m.uncertainty, m.lo, m.hi)] +
                   [m.source, m.convention or ""] + [_cell_text(m.conditions.get(c)) for c in condition_names] +
                   [m.note])
    write_text_atomic(os.fspath(path), buf.getvalue())
    return path
