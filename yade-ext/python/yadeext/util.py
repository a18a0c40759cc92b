"""Small helpers every layer uses, in one place: atomic writes, TOML reading, number checks, JSON
cleaning, the progress line. Standard library only (the YADE side imports it inside YADE's
interpreter, where neither NumPy nor the engine may be assumed).

    from yadeext.util import Fields, read_toml, write_json_atomic
    f = Fields("studies/repose/t.toml", TestFileError)       # errors name the file ...
    f.number("run.threads", 0, 1, 1024, integer=True)       # ... and the field and its range:
    # TestFileError: studies/repose/t.toml: field 'run.threads': must be in [1, 1024], got 0
    cfg = read_toml(path, "test file", TestFileError)       # missing / unreadable / malformed: the same error
    writable_folder("out/run1")                             # made and checked writable before a long run
    write_json_atomic("out/result.json", result, indent=2)  # strict JSON (NaN -> null), temp + rename
"""
import contextlib
import copy
import errno
import hashlib
import json
import math
import numbers
import os
import shutil
import sys
import tempfile
import time
import tomllib
import uuid

__all__ = ["write_rows_csv", "interval_text", "or_list", "Fields", "Checked", "read_toml", "temporary_path", "atomic_path", "write_text_atomic",
           "write_bytes_atomic", "copy_file_atomic", "writable_folder", "os_error_text", "write_json_atomic", "plain", "toml_text", "ProgressLine",
           "release_shift_m", "release_chunks"]


# ------------------------------------------------------------------------------------ layered fill
# (here because both staged runners use them: the YADE worker may import nothing but this module)

def release_shift_m(free_tops_m, layer_bottoms_m, clearance_m):
    """The vertical move of a layer at its release: down until its lowest bottom is clearance_m above
    the highest top of the free spheres (not moved if none is free), never up."""
    if not len(free_tops_m):
        return 0.0
    return min(0.0, max(free_tops_m) + clearance_m - min(layer_bottoms_m))


def release_chunks(interval_s, dt, snapshot_every_s):
    """The step counts one release interval is run in: a whole number of steps (at least one) in all,
    in chunks of one snapshot period so that the periodic snapshots fall inside it."""
    n = max(1, int(round(interval_s / dt)))
    c = n if snapshot_every_s is None else max(1, min(n, int(round(snapshot_every_s / dt))))
    return [c] * (n // c) + ([n % c] if n % c else [])


# ------------------------------------------------------------------------------------ number checks

def _fmt(x):
    return "inf" if x == math.inf else "-inf" if x == -math.inf else "%g" % x


def interval_text(lo=None, hi=None, lo_open=False, hi_open=False):
    """'(0, 1]', '[1, 1024]', '[0, inf)': the allowed range as the errors print it."""
    lo_open = lo_open or lo is None or lo == -math.inf
    hi_open = hi_open or hi is None or hi == math.inf
    return "%s%s, %s%s" % ("(" if lo_open else "[", _fmt(-math.inf if lo is None else lo),
                           _fmt(math.inf if hi is None else hi), ")" if hi_open else "]")


def or_list(names):
    """"'a', 'b' or 'c'": choices as an error names them."""
    q = ["%r" % n for n in names]
    return q[0] if len(q) == 1 else "%s or %s" % (", ".join(q[:-1]), q[-1])


def _is_number(v):
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


class Fields:
    """Checks of one input's fields, raising ``error`` with the input's name (a file, a scene, an
    argument's owner), the field and what is allowed:

        <where>: field '<field>': must be in (0, 1], got 1.5
        <where>: field '<field>': must be a finite real number in (0, 1], got '1.5'

    With ``arguments=True`` (a Python API) the field is named as an argument:
    ``<where>: <field> must be in (0, 1], got 1.5``."""

    def __init__(self, where, error=ValueError, arguments=False):
        self.where = where
        self.error = error
        self.arguments = arguments

    def message(self, field, what):
        if self.arguments:
            return "%s: %s %s" % (self.where, field, what) if self.where else "%s %s" % (field, what)
        return "%s: field %r: %s" % (self.where, field, what)

    def fail(self, field, what):
        raise self.error(self.message(field, what))

    def number(self, field, value, lo=None, hi=None, *, lo_open=False, hi_open=False, integer=False,
               allowed=None):
        """A finite real number (an int with integer=True) in the range; NumPy scalars pass, bool does
        not. ``allowed`` replaces the printed range (e.g. with its unit and meaning)."""
        rng = allowed or interval_text(lo, hi, lo_open, hi_open)
        if hasattr(value, "tolist") and not isinstance(value, (list, tuple)):
            value = value.tolist()  # NumPy scalar (a 0-d array too)
        if not _is_number(value) or not math.isfinite(float(value)):
            self.fail(field, "must be a finite real number in %s, got %r" % (rng, value))
        v = float(value)
        if integer and not v.is_integer():
            self.fail(field, "must be an integer in %s, got %r" % (rng, value))
        ok = True
        if lo is not None:
            ok = v > lo if lo_open else v >= lo
        if hi is not None:
            ok = ok and (v < hi if hi_open else v <= hi)
        if not ok:
            self.fail(field, "must be in %s, got %r" % (rng, value))
        return int(v) if integer else v

    def integer(self, field, value, lo=None, hi=None, **kw):
        return self.number(field, value, lo, hi, integer=True, **kw)

    def choice(self, field, value, allowed):
        """One of ``allowed`` (printed as given)."""
        if isinstance(value, (list, dict)) or value not in allowed:
            self.fail(field, "= %r; allowed: %s" % (value, list(allowed)))
        return value


# ------------------------------------------------------------------------------------ checked inputs

class Checked(dict):
    """A dict that one validation pass made: the layers below take it as it is, as long as its content
    is what was checked (``intact``). An edited one -- a field set on it, or on a table inside it --
    is no longer intact and is validated again where it is used; a copy (copy.deepcopy) is a plain
    dict, made to be edited."""

    def seal(self):
        self._fingerprint = _fingerprint(self)
        return self

    def intact(self):
        return getattr(self, "_fingerprint", None) == _fingerprint(self)

    def __deepcopy__(self, memo):
        return copy.deepcopy(dict(self), memo)


def _fingerprint(d):
    text = json.dumps(d, sort_keys=True, separators=(",", ":"), default=repr)
    return hashlib.sha256(text.encode()).hexdigest()


# ------------------------------------------------------------------------------------ files

def read_toml(path, what="file", error=ValueError):
    """The TOML file at ``path`` as a dict; ``error`` naming the file if it is missing, cannot be read
    (a folder, no permission, an I/O error), is not UTF-8 text or is malformed."""
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise error("%s: no such %s (the file is missing)" % (path, what)) from None
    except OSError as e:
        raise error("%s: the %s cannot be read: %s" % (path, what, e.strerror or e)) from None
    except UnicodeDecodeError as e:
        raise error("%s: the %s is not UTF-8 text (byte %d): not a TOML file?" % (path, what, e.start)) from None
    except tomllib.TOMLDecodeError as e:
        raise error("%s: not valid TOML: %s" % (path, e)) from None


def temporary_path(path, suffix=""):
    """A unique name in ``path``'s folder for writing it first (same file system: the rename is atomic)."""
    folder, base = os.path.split(os.path.abspath(os.fspath(path)))
    return os.path.join(folder, ".%s.%d.%s.tmp%s" % (base, os.getpid(), uuid.uuid4().hex[:12], suffix))


@contextlib.contextmanager
def atomic_path(path, suffix=""):
    """``with atomic_path(p) as tmp:`` write tmp (any writer: VTK, matplotlib, NumPy); on success it
    replaces p at once, on an error it is removed and p is left as it was. ``suffix`` keeps an
    extension a writer reads the format from (".png"). An OSError that names no file or only the
    temporary one (a full disk: ENOSPC from write or fsync) is raised again naming ``path``, so the
    message says which result could not be written."""
    tmp = temporary_path(path, suffix)
    try:
        yield tmp
        if not os.path.isfile(tmp):
            raise OSError("nothing was written to %s for %s" % (tmp, path))
        os.replace(tmp, path)
    except BaseException as e:
        with contextlib.suppress(OSError):
            os.remove(tmp)
        if isinstance(e, OSError) and e.errno is not None and e.filename in (None, tmp):
            raise OSError(e.errno, e.strerror or os.strerror(e.errno), os.fspath(path)) from e
        raise


def write_bytes_atomic(path, data):
    """``data`` written to a temporary file in the same folder, fsynced, then renamed onto ``path``."""
    with atomic_path(path) as tmp:
        with open(tmp, "xb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
    return path


def copy_file_atomic(source, path):
    """``source`` copied onto ``path`` (contents and times, like shutil.copy2) through a temporary file:
    a full disk mid-copy leaves ``path`` as it was and the error names ``path``."""
    with atomic_path(path) as tmp:
        shutil.copy2(source, tmp)
    return path


def write_text_atomic(path, text):
    """UTF-8 text with "\\n" line ends, written atomically (see write_bytes_atomic)."""
    return write_bytes_atomic(path, text.encode("utf-8"))


def write_rows_csv(path, rows, float_format="%.6g"):
    """Rows (dicts with the first row's keys) as CSV, floats as float_format, written atomically;
    nothing is written for no rows."""
    import csv
    import io
    if not rows:
        return None
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (float_format % v if isinstance(v, float) else v) for k, v in r.items()})
    return write_text_atomic(path, buf.getvalue())


def write_json_atomic(path, obj, strict=True, **dump_options):
    """JSON written atomically. strict (default): plain(obj) and no NaN (strict JSON has none);
    strict=False dumps obj as json.dumps would. dump_options go to json.dumps (indent, sort_keys)."""
    text = json.dumps(plain(obj), allow_nan=False, **dump_options) if strict else json.dumps(obj, **dump_options)
    return write_text_atomic(path, text)


def writable_folder(path):
    """Make folder ``path`` (and its parents) and check that a file can be created in it, so that an
    output folder that cannot be used fails before a long run rather than after it. Returns path;
    raises OSError naming the folder (not a folder, no permission, read-only file system, full
    disk)."""
    if os.path.exists(path) and not os.path.isdir(path):
        raise NotADirectoryError(errno.ENOTDIR, "exists and is not a folder", os.fspath(path))
    try:
        os.makedirs(path, exist_ok=True)
    except NotADirectoryError as e:
        raise NotADirectoryError(e.errno, "cannot be made: a part of the path is a file, not a folder",
                                 os.fspath(path)) from e
    try:
        fd, probe = tempfile.mkstemp(prefix=".write-check-", dir=path)
    except OSError as e:
        raise OSError(e.errno, e.strerror or str(e), os.fspath(path)) from e
    os.close(fd)
    os.remove(probe)
    return path


def os_error_text(e):
    """One line for an OSError: "<path>: <reason> (<ERRNO name>)" -- "out/a: Not a directory (ENOTDIR)";
    both paths for a rename or copy ("a -> b: ..."); the reason alone when the error names no file."""
    reason = e.strerror or (e.args[0] if e.args else type(e).__name__)
    code = errno.errorcode.get(e.errno) if isinstance(e.errno, int) else None
    text = "%s (%s)" % (reason, code) if code else str(reason)
    if e.filename is None:
        return text
    names = os.fspath(e.filename) if not isinstance(e.filename, int) else "file descriptor %d" % e.filename
    if e.filename2 is not None:
        names = "%s -> %s" % (names, os.fspath(e.filename2))
    return "%s: %s" % (names, text)


# ------------------------------------------------------------------------------------ JSON

def plain(obj):
    """A JSON-able copy: NumPy scalars and arrays to Python numbers and lists, tuples to lists, paths
    to str, NaN and infinities to None (strict JSON has none), other objects to their str."""
    if isinstance(obj, dict):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, int):
        return int(obj)
    if isinstance(obj, float):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    tolist = getattr(obj, "tolist", None)  # NumPy scalars and arrays
    if tolist is not None:
        return plain(tolist())
    return str(obj)


# ------------------------------------------------------------------------------------ TOML

def _toml_key(k):
    k = str(k)
    return k if k and all(c.isalnum() or c in "_-" for c in k) else json.dumps(k, ensure_ascii=False)


def _toml_value(v, where):
    # JSON's string escapes are valid TOML basic-string escapes
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, numbers.Integral):
        return str(int(v))
    if isinstance(v, numbers.Real):
        x = float(v)
        return repr(x) if math.isfinite(x) else ("nan" if x != x else ("inf" if x > 0 else "-inf"))
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x, where) for x in v if x is not None) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join("%s = %s" % (_toml_key(k), _toml_value(x, where + "." + str(k)))
                                for k, x in v.items() if x is not None) + " }"
    raise TypeError("toml_text: %s: cannot write %r (%s) as TOML" % (where, v, type(v).__name__))


def toml_text(tables, inline=()):
    """TOML text of a dict of tables (sections); a value None is left out (TOML has no null).
    Nested dicts become [a.b] tables, except keys named in ``inline`` (written as inline tables,
    e.g. an adhesion block). Only what tomllib reads back as the same dict is written."""
    lines = []

    def table(name, d):
        scalars = [(k, v) for k, v in d.items() if v is not None and (not isinstance(v, dict) or k in inline)]
        subs = [(k, v) for k, v in d.items() if isinstance(v, dict) and k not in inline]
        if scalars or not subs:
            lines.append("[%s]" % name)
            lines.extend("%s = %s" % (_toml_key(k), _toml_value(v, name + "." + str(k))) for k, v in scalars)
            lines.append("")
        for k, v in subs:
            table(name + "." + _toml_key(k), v)
    for name, d in tables.items():
        if not isinstance(d, dict):
            raise TypeError("toml_text: top-level %r must be a table, got %r" % (name, d))
        table(_toml_key(name), d)
    return "\n".join(lines)


# ------------------------------------------------------------------------------------ progress

class ProgressLine:
    """A periodic progress line with rate and ETA for long runs (stderr, one line every few seconds)."""

    def __init__(self, total, label="run", unit="s", interval_s=2.0, stream=None, particles=0):
        self.total = float(total)
        self.label = label
        self.unit = unit
        self.interval_s = interval_s
        self.stream = stream if stream is not None else sys.stderr
        self.particles = particles
        self.start = time.perf_counter()
        self.last = self.start
        self.steps = 0

    def update(self, done, steps_done, force=False):
        now = time.perf_counter()
        if not force and now - self.last < self.interval_s:
            return
        self.last = now
        elapsed = now - self.start
        frac = min(max(done / self.total, 0.0), 1.0) if self.total > 0 else 1.0
        eta = elapsed * (1.0 - frac) / frac if frac > 0 else float("inf")
        rate = self.particles * steps_done / elapsed if elapsed > 0 else 0.0
        self.stream.write(
            f"[{self.label}] {100 * frac:5.1f}%  {done:.4g}/{self.total:.4g} {self.unit}  "
            f"{steps_done} steps  {rate:.3g} particle-steps/s  elapsed {elapsed:.1f} s  ETA {eta:.1f} s\n")
        self.stream.flush()
