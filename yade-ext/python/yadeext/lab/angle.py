"""Automatic angle-of-repose measurement from particle positions, bulk density, profile plot.

The three repose tests leave three shapes, each measured by one function:

- ``measure_cone``   conical heap on a base plate (cylinder lift): height falls with the
                     distance r from a vertical axis;
- ``measure_crater`` inverted cone around a floor orifice (drained test): height rises with r;
- ``measure_wedge``  slope inside a box (box test, gate side) or one side of a V trough
                     (slot orifice): height varies along a horizontal direction x.

Method (details and the reasons in docs/angle_measurement.md): the free surface is the
highest sphere top (z + radius) in each square horizontal cell of side ``bin_width_m``
(default: the mean diameter; empty cells are discarded).  Each cell's top sphere is
assigned to an azimuthal sector (cone, crater) or a strip across the width (wedge) and gives
one surface point (its horizontal coordinate r or x, its top height).  Per sector a straight
line is fitted by least squares over the central ``band`` of the slope, in fractions of the
slope's horizontal extent measured from the toe (0) to the crest (1): the toe is where the
fitted line meets the base, the crest where it reaches the sector's highest point, both
clamped to the data limits; the band is refined until it stops changing.  Angle of a
sector = atan(|slope|); result = mean over the usable sectors, spread = their standard
deviation (ddof=1); a fit pooled over every usable sector's band is reported too.

Conventions (``CONVENTIONS``; docs/angle_measurement.md shows them side by side): labs read a heap
in different ways and the readings differ by several degrees on the same heap (a rounded crest and a
run-out skirt pull them apart), so every measurement reports each of them under its name and a test
file's ``[measure] convention`` says which one is *the* angle:

- ``central_flank``  the per-sector line over the central band of the slope's extent (above);
- ``height_band``    the per-sector line over the surface points between fractions (lo, hi) of the
                     sector's heap height (default 20-80 %: a line "over the slope", ignoring crest
                     and toe by height rather than by extent);
- ``height_base``    the height-base reading tan(phi) = h / r_base (heap-test standards read a height
                     and a base diameter): the rise between two contours of the median surface
                     profile over their horizontal distance. The base contour is where, walking
                     from the crest towards the toe, the surface falls below ``base_level_dmean``
                     mean diameters above the floor (1.5: past the last place more than one
                     particle layer deep, so a one-layer skirt is not base); the top contour lies
                     as far below the top (the apex of a cone is one or two spheres, no
                     measurement; on a sharp cone with its apex on the axis the two-contour
                     reading equals h / r_base). Where the slope meets a wall above the floor (box
                     gate, orifice edge) the wall's edge is the base point, at its surface height;
- ``pooled``         one line through the band points of every usable sector together (no spread).

SI units: metres, kilograms, degrees only in names that say ``_deg``.
"""

import math
import os
from dataclasses import dataclass

import numpy as np

from yadeext.core import crmath

from yadeext.util import Fields, atomic_path, plain

# A sector's fit needs this many surface cells in its band (fewer: not a slope, skipped).
MIN_BAND_CELLS = 5
# A sector's fitted slope must rise at least this many mean diameters between toe and crest;
# below that it is a few scattered particles, not a heap flank.
MIN_RISE_DIAMETERS = 3.0
# Band refinement converges in 2-4 passes on real heaps; the cap only stops a cycle.
MAX_REFINE_PASSES = 20
# Points farther than this many robust standard deviations (1.4826 MAD) from a sector's line
# are left out of its fit (3: keeps 99.7 % of Gaussian roughness).
OUTLIER_MADS = 3.0

# The named readings a measurement reports, in the order reports list them; the first is the default.
CONVENTIONS = ("central_flank", "height_band", "height_base", "pooled")
DEFAULT_CONVENTION = CONVENTIONS[0]
# height_band's default band: 20-80 % of the heap height
HEIGHT_BAND = (0.2, 0.8)
# height_base's base contour, in mean diameters of surface (sphere top) height above the floor:
# one layer lying on the floor reads 1.0, two ~1.8
BASE_LEVEL_DMEAN = 1.5


@dataclass
class AngleResult:
    """Outcome of one angle measurement.

    angle_deg: mean of the per-sector angles; spread_deg: their standard deviation (ddof=1);
    sector_angles_deg: per usable sector, in sector order (sector_ids_used says which);
    fit_residual_m: RMS vertical residual of all per-sector line fits over their bands;
    pooled_angle_deg: one line fitted to the band points of every usable sector together;
    heap_height_m: highest surface point above base_z (usable sectors);
    heap_radius_m: mean toe coordinate (distance from the axis for cone/crater, position
    along `direction` from `origin` for a wedge) where the fitted surface meets the base,
    clamped to the data; slope_extent_m: mean horizontal toe-to-crest length;
    method: the settings and particle counts; profile: per sector a dict with the surface
    points (coord_m, surface_z_m), the band mask and limits, the fit and why it was skipped.
    conventions: {name: {angle_deg, spread_deg, sector_angles_deg, sectors_used, definition}} for
    each of CONVENTIONS (angle_deg is the central_flank one; pooled has no per-sector angles).
    """
    angle_deg: float
    spread_deg: float
    sector_angles_deg: list
    sector_ids_used: list
    sectors_used: int
    sectors_total: int
    fit_residual_m: float
    pooled_angle_deg: float
    heap_height_m: float
    heap_radius_m: float
    slope_extent_m: float
    method: dict
    profile: list
    conventions: dict = None

    def reading(self, convention):
        """The angle [deg] under one of CONVENTIONS (None when that reading had < 2 usable sectors)."""
        if convention not in CONVENTIONS:
            raise ValueError("convention must be one of %s, got %r" % (list(CONVENTIONS), convention))
        return self.conventions[convention]["angle_deg"]

    def to_dict(self, include_profile=False):
        """JSON-able summary; the per-sector point arrays only with include_profile=True."""
        out = {k: plain(getattr(self, k)) for k in (
            "angle_deg", "spread_deg", "sector_angles_deg", "sector_ids_used", "sectors_used",
            "sectors_total", "fit_residual_m", "pooled_angle_deg", "heap_height_m",
            "heap_radius_m", "slope_extent_m", "method", "conventions")}
        arrays = ("coord_m", "surface_z_m", "in_band", "inlier")
        out["sectors"] = [{k: plain(v) for k, v in p.items()
                           if include_profile or k not in arrays} for p in self.profile]
        return out


# ----------------------------------------------------------------------------- validation

def _particles(centers, radii):
    x = np.asarray(centers, dtype=float)
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"centers must have shape (N, 3), got {x.shape}")
    if len(x) == 0:
        raise ValueError("centers is empty: need the particles of a heap")
    if not np.all(np.isfinite(x)):
        raise ValueError("centers must be finite (NaN/inf found)")
    r = np.asarray(radii, dtype=float)
    if r.ndim == 0:
        r = np.full(len(x), float(r))
    if r.shape != (len(x),):
        raise ValueError(f"radii must be a scalar or have shape ({len(x)},), got {r.shape}")
    if not np.all(np.isfinite(r)) or np.any(r <= 0):
        raise ValueError(f"radii must be finite and > 0 m, got min {np.nanmin(r)!r}")
    return x, r


_ARGS = Fields("", arguments=True)


def _finite(name, v):
    return _ARGS.number(name, v)


def _positive_or_none(name, v):
    return None if v is None else _ARGS.number(name, v, 0.0, None, lo_open=True)


def _count(name, v, lo=2):
    return _ARGS.integer(name, v, lo)


def _band(band, name="band"):
    try:
        lo, hi = (float(b) for b in band)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (lo, hi) with 0 <= lo < hi <= 1, got {band!r}") \
            from None
    if not (0.0 <= lo < hi <= 1.0):
        raise ValueError(f"{name} must be a pair (lo, hi) with 0 <= lo < hi <= 1, got {band!r}")
    return lo, hi


def _range(name, v):
    """A pair (lo, hi) of finite numbers with lo < hi [m]."""
    try:
        lo, hi = (float(q) for q in v)
    except (TypeError, ValueError):
        lo = hi = float("nan")
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f"{name} must be a pair (lo, hi) of finite numbers with lo < hi [m], "
                         f"got {v!r}")
    return lo, hi


def _xy(name, v):
    a = np.asarray(v, dtype=float).ravel()
    if a.shape not in ((2,), (3,)) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be 2 (or 3) finite numbers, got {v!r}")
    return a


def _horizontal_unit(name, v):
    a = _xy(name, v)
    # sums of products, not np.linalg.norm or @ (BLAS picks its kernels, and their rounding, by CPU)
    n = math.sqrt(float(np.sum(a * a)))
    if n == 0.0:
        raise ValueError(f"{name} must be a non-zero horizontal vector, got {v!r}")
    if a.size == 3 and abs(a[2]) > 1e-9 * n:
        raise ValueError(f"{name} must be horizontal (z component 0), got {v!r}")
    return a[:2] / math.sqrt(float(a[0] * a[0] + a[1] * a[1]))


# ----------------------------------------------------------------------------- surface

def _surface_cells(u, v, top, cell_m):
    """Index of the highest sphere top in each non-empty square cell of side cell_m.

    Cells of one fixed area everywhere (not sector-by-radius bins, whose area grows with r):
    the highest of more particles sits higher, so bins of growing area would tilt the profile."""
    iu = np.floor(u / cell_m).astype(np.int64)
    iv = np.floor(v / cell_m).astype(np.int64)
    iu -= iu.min()
    iv -= iv.min()
    key = iu * (int(iv.max()) + 1) + iv
    order = np.lexsort((top, key))  # by cell, then by height: last of each cell is its top
    ks = key[order]
    last = np.ones(len(ks), dtype=bool)
    last[:-1] = ks[1:] != ks[:-1]
    return order[last]


def _line(c, h):
    """Least-squares h = slope c + intercept (centred: no loss of precision far from 0)."""
    cm, hm = c.mean(), h.mean()
    sxx = float(((c - cm) * (c - cm)).sum())
    if sxx <= 0.0:
        return None
    slope = float(((c - cm) * (h - hm)).sum()) / sxx
    return slope, float(hm - slope * cm)


def _robust_line(c, h):
    """Line fit that drops points more than OUTLIER_MADS robust sigmas off the line.

    Gaps in the surface layer (a cell whose top sphere is a buried one) leave single deep
    points; a plain least-squares fit lets a few of them tilt a sector by a degree.
    Returns (slope, intercept, inlier mask) or None."""
    keep = np.ones(len(c), dtype=bool)
    fit = None
    for _ in range(MAX_REFINE_PASSES):
        if keep.sum() < MIN_BAND_CELLS:
            return None
        fit = _line(c[keep], h[keep])
        if fit is None:
            return None
        res = h - (fit[0] * c + fit[1])
        mad = float(np.median(np.abs(res[keep] - np.median(res[keep]))))
        new = np.abs(res) <= OUTLIER_MADS * 1.4826 * mad if mad > 0 else keep
        if np.array_equal(new, keep):
            break
        keep = new
    return fit[0], fit[1], keep


def _fit_sector(c, h, band, sign, min_rise_m):
    """Fit one sector's flank; h is the height above the base.  sign: +1 rising with c."""
    nan = float("nan")
    info = {"n_cells": int(len(c)), "used": False, "reason": "", "angle_deg": nan,
            "slope": nan, "intercept_m": nan, "band_m": [nan, nan], "toe_m": nan,
            "crest_m": nan, "converged": False, "in_band": np.zeros(len(c), dtype=bool),
            "inlier": np.zeros(len(c), dtype=bool)}
    if len(c) < MIN_BAND_CELLS:
        info["reason"] = f"{len(c)} surface cells (need >= {MIN_BAND_CELLS})"
        return info
    top = float(h.max())
    cmin, cmax = float(c.min()), float(c.max())
    # First guess by height (as IMSBC reads at half height); then by the slope's extent.
    sel = (h >= band[0] * top) & (h <= band[1] * top)
    seen = []
    for _ in range(MAX_REFINE_PASSES):
        fit = _robust_line(c[sel], h[sel]) if sel.sum() >= MIN_BAND_CELLS else None
        if fit is None:
            n_band = int(sel.sum())
            # two ways to get here: too few cells in the band, or enough cells whose robust fit failed
            info["reason"] = (f"{n_band} cells in the band (need >= {MIN_BAND_CELLS})" if n_band < MIN_BAND_CELLS
                              else f"no line through the band's {n_band} cells (fewer than {MIN_BAND_CELLS} left "
                                   "after dropping outliers, or all at one position)")
            return info
        slope, icpt, inl = fit
        if slope * sign <= 0.0:
            info["reason"] = "no slope of the expected sign in the band"
            return info
        toe = min(max(-icpt / slope, cmin), cmax)
        crest = min(max((top - icpt) / slope, cmin), cmax)
        a, b = sorted((toe + band[0] * (crest - toe), toe + band[1] * (crest - toe)))
        new = (c >= a) & (c <= b)
        if np.array_equal(new, sel):
            info["converged"] = True
            break
        # A band flipping between two sets of cells (one on its edge): take the later one.
        if any(np.array_equal(new, old) for old in seen):
            sel = new
            break
        seen.append(sel)
        sel = new
    # The reported line is fitted to the reported band.
    fit = _robust_line(c[sel], h[sel]) if sel.sum() >= MIN_BAND_CELLS else None
    if fit is None or fit[0] * sign <= 0.0:
        info["reason"] = "band refinement left no usable slope"
        return info
    slope, icpt, inl = fit
    inlier = np.zeros(len(c), dtype=bool)
    inlier[np.flatnonzero(sel)[inl]] = True
    rise = abs(slope) * abs(crest - toe)
    info.update(slope=slope, intercept_m=icpt, band_m=[a, b], toe_m=toe, crest_m=crest,
                in_band=sel, inlier=inlier, angle_deg=crmath.degrees(crmath.arctan(abs(slope))),
                residuals=h[inlier] - (slope * c[inlier] + icpt))
    if rise < min_rise_m:
        info["reason"] = f"slope rises {rise:.3g} m (need >= {min_rise_m:.3g} m)"
    else:
        info["used"] = True
    return info


def _median_profile(c, h, cell_m):
    """Median surface height per bin of width cell_m along c (non-empty bins, in order of c):
    (bin's mean c, median h). One stray sphere does not move a median, so contours read from it
    are not set by a lone particle on the floor or perched high."""
    k = np.floor((c - c.min()) / cell_m).astype(np.int64)
    cuts = np.flatnonzero(np.diff(k)) + 1  # c is sorted
    cs = np.array([g.mean() for g in np.split(c, cuts)])
    hs = np.array([float(np.median(g)) for g in np.split(h, cuts)])
    return cs, hs


def _crossing(cs, hs, start, step, level, falling):
    """Walk the profile from index start by step until its height goes below level (falling) or
    reaches it (not falling); the crossing's c, interpolated between the two bins, and its index.
    (None, None) if the walk leaves the data first."""
    i = start + step
    while 0 <= i < len(cs):
        if (hs[i] < level) if falling else (hs[i] >= level):
            h0, h1 = hs[i - step], hs[i]
            f = (level - h0) / (h1 - h0) if h1 != h0 else 1.0
            return float(cs[i - step] + f * (cs[i] - cs[i - step])), i
        i += step
    return None, None


def _height_band_reading(c, h, sign, height_band, cell_m):
    """height_band: robust line over the points between fractions of the sector's heap height
    (the top of its median profile, so one perched sphere does not set the height)."""
    if len(c) < MIN_BAND_CELLS:
        return float("nan"), "%d surface cells" % len(c)
    top = float(np.max(_median_profile(c, h, cell_m)[1]))
    sel = (h >= height_band[0] * top) & (h <= height_band[1] * top)
    fit = _robust_line(c[sel], h[sel]) if sel.sum() >= MIN_BAND_CELLS else None
    if fit is None or fit[0] * sign <= 0.0:
        return float("nan"), "no slope of the expected sign between %g and %g of the height" % height_band
    return crmath.degrees(crmath.arctan(abs(fit[0]))), ""


def _height_base_reading(c, h, sign, cell_m, base_level_m, min_rise_m):
    """height_base: (h_top - h_base) / |c_top - c_base| on the sector's median profile."""
    if len(c) < MIN_BAND_CELLS:
        return float("nan"), "%d surface cells" % len(c), {}
    cs, hs = _median_profile(c, h, cell_m)
    k = int(np.argmax(hs))
    top = float(hs[k])
    if top < min_rise_m:   # the central flank's rule: a slope rises >= MIN_RISE_DIAMETERS
        return float("nan"), "heap %.3g m high (need >= %.3g m)" % (top, min_rise_m), {}
    toe_step = 1 if sign < 0 else -1  # from the crest towards the toe
    c_base, i_base = _crossing(cs, hs, k, toe_step, base_level_m, falling=True)
    h_base = base_level_m
    if c_base is None:
        # the slope meets a wall above the floor (box gate, orifice edge): its edge is the base
        i_base = 0 if toe_step < 0 else len(cs) - 1
        c_base, h_base = float(cs[i_base]), float(hs[i_base])
    # the top contour as far below the top as the base contour is above the floor: the apex itself
    # is one or two spheres, whose height is no measurement (on a sharp cone with its apex on the
    # axis the secant equals h / r_base exactly)
    h_top = top - base_level_m
    c_top, _ = _crossing(cs, hs, i_base, -toe_step, h_top, falling=False)
    if c_top is None:
        return float("nan"), "no top contour", {}
    run = abs(c_base - c_top)
    if run <= 0.0 or h_top <= h_base:
        return float("nan"), "base and top contours %.3g m apart, %.3g m high" % (run, h_top - h_base), {}
    return (crmath.degrees(crmath.arctan((h_top - h_base) / run)), "",
            {"base_m": c_base, "base_height_m": h_base, "top_m": c_top, "top_height_m": h_top})


def _conventions(profile, used, pooled_deg, method):
    """{name: summary} for CONVENTIONS from the per-sector readings in profile."""
    definitions = {
        "central_flank": "per-sector line over the central %g-%g of the slope's toe-to-crest extent"
                         % tuple(method["band"]),
        "height_band": "per-sector line over %g-%g of the sector's heap height" % tuple(method["height_band"]),
        "height_base": "per-sector (h_top - h_base) / |c_top - c_base| on the median surface profile: base "
                       "contour %g mean diameters above the floor, top contour as far below the top"
                       % method["base_level_dmean"],
        "pooled": "one line through the central-flank band points of every usable sector"}
    out = {}
    for name in CONVENTIONS:
        if name == "pooled":
            out[name] = {"angle_deg": pooled_deg, "spread_deg": None, "sector_angles_deg": [],
                         "sectors_used": len(used), "definition": definitions[name]}
            continue
        ok = [p for p in (used if name == "central_flank" else profile)
              if math.isfinite(p["conventions"][name]["angle_deg"])]
        a = [float(p["conventions"][name]["angle_deg"]) for p in ok]
        out[name] = {"angle_deg": float(np.mean(a)) if len(a) >= 2 else None,
                     "spread_deg": float(np.std(a, ddof=1)) if len(a) >= 2 else None,
                     "sector_angles_deg": a, "sector_ids_used": [p["sector"] for p in ok],
                     "sectors_used": len(a), "definition": definitions[name]}
    return out


def _measure(coord, u, v, group, n_groups, top_z, base_z, band, sign, cell_m, diameter_m,
             labels, method, height_band=HEIGHT_BAND, base_level_dmean=BASE_LEVEL_DMEAN):
    """Common part: surface cells, per-group fits, aggregation."""
    cells = _surface_cells(u, v, top_z, cell_m)
    c_all, z_all, g_all = coord[cells], top_z[cells], group[cells]
    min_rise_m = MIN_RISE_DIAMETERS * diameter_m
    profile = []
    for k in range(n_groups):
        m = g_all == k
        order = np.argsort(c_all[m], kind="stable")
        c, z = c_all[m][order], z_all[m][order]
        info = _fit_sector(c, z - base_z, band, sign, min_rise_m)
        hb, why_hb = _height_band_reading(c, z - base_z, sign, height_band, cell_m)
        hbase, why_base, contours = _height_base_reading(c, z - base_z, sign, cell_m, base_level_dmean * diameter_m,
                                                         min_rise_m)
        info["conventions"] = {"central_flank": {"angle_deg": info["angle_deg"] if info["used"] else float("nan")},
                               "height_band": {"angle_deg": hb, "reason": why_hb},
                               "height_base": dict(contours, angle_deg=hbase, reason=why_base)}
        info["sector"] = k
        info["range"] = labels[k]
        info["coord_m"] = c
        info["surface_z_m"] = z
        info["intercept_z_m"] = info.pop("intercept_m") + base_z
        profile.append(info)
    used = [p for p in profile if p["used"]]
    name = method["groups_name"]
    if len(used) < 2:
        why = "; ".join(f"{name[:-1]} {p['sector']}: {p['reason']}" for p in profile
                        if not p["used"])
        raise ValueError(f"only {len(used)} of {n_groups} {name} usable (need >= 2; "
                         f"check {name}, band, base_z and the particle data): {why}")
    angles = np.array([p["angle_deg"] for p in used])
    res = np.concatenate([p.pop("residuals") for p in used])
    for p in profile:
        p.pop("residuals", None)
    cb = np.concatenate([p["coord_m"][p["inlier"]] for p in used])
    hb = np.concatenate([p["surface_z_m"][p["inlier"]] for p in used])
    pooled = _line(cb, hb)
    pooled_deg = crmath.degrees(crmath.arctan(abs(pooled[0])))
    method = dict(method, height_band=list(height_band), base_level_dmean=base_level_dmean)
    return AngleResult(
        angle_deg=float(angles.mean()),
        spread_deg=float(angles.std(ddof=1)),
        sector_angles_deg=[float(a) for a in angles],
        sector_ids_used=[p["sector"] for p in used],
        sectors_used=len(used),
        sectors_total=n_groups,
        fit_residual_m=float(np.sqrt(np.mean(res * res))),
        pooled_angle_deg=pooled_deg,
        heap_height_m=float(max(p["surface_z_m"].max() for p in used) - base_z),
        heap_radius_m=float(np.mean([p["toe_m"] for p in used])),
        slope_extent_m=float(np.mean([abs(p["crest_m"] - p["toe_m"]) for p in used])),
        method=method,
        profile=profile,
        conventions=_conventions(profile, used, pooled_deg, method))


def _conventions_args(height_band, base_level_dmean):
    hb = _band(height_band, "height_band")
    return hb, _ARGS.number("base_level_dmean", base_level_dmean, 0.0, 20.0, lo_open=True)


def _radial(kind, centers, radii, axis_xy, base_z, sectors, band, bin_width_m, r_max_m,
            r_min_m, sign, height_band, base_level_dmean):
    x, r = _particles(centers, radii)
    height_band, base_level_dmean = _conventions_args(height_band, base_level_dmean)
    axis = _xy("axis_xy", axis_xy)[:2]
    base_z = _finite("base_z", base_z)
    sectors = _count("sectors", sectors)
    band = _band(band)
    bin_width_m = _positive_or_none("bin_width_m", bin_width_m)
    r_max_m = _positive_or_none("r_max_m", r_max_m)
    if r_min_m is not None:
        r_min_m = _finite("r_min_m", r_min_m)
        if r_min_m < 0 or (r_max_m is not None and r_min_m >= r_max_m):
            raise ValueError(f"r_min_m must be >= 0 m and < r_max_m, got {r_min_m!r}")
    dx, dy = x[:, 0] - axis[0], x[:, 1] - axis[1]
    rho = np.sqrt(dx * dx + dy * dy)  # not np.hypot: libm's, CPU-dependent in the last bit
    below = x[:, 2] < base_z  # ran off the plate / fell through the orifice
    outside = ((rho > r_max_m) if r_max_m is not None else np.zeros(len(x), bool)) | \
        ((rho < r_min_m) if r_min_m is not None else np.zeros(len(x), bool))
    keep = ~below & ~outside
    if not keep.any():
        raise ValueError(f"no particle left: all are below base_z={base_z} m or outside "
                         f"r_min_m/r_max_m ({r_min_m}, {r_max_m})")
    d_m = 2.0 * float(r[keep].mean())
    cell = bin_width_m if bin_width_m is not None else d_m
    phi = crmath.arctan2(dy[keep], dx[keep])
    grp = np.floor((phi + math.pi) / (2.0 * math.pi) * sectors).astype(np.int64) % sectors
    step = 360.0 / sectors
    labels = [[-180.0 + k * step, -180.0 + (k + 1) * step] for k in range(sectors)]
    method = {"kind": kind, "coordinate": "distance from the axis r [m]",
              "groups_name": "sectors", "group_range_unit": "azimuth deg (from +x)",
              "sectors": sectors, "band": list(band), "bin_width_m": cell,
              "mean_diameter_m": d_m, "axis_xy": axis.tolist(), "base_z": base_z,
              "r_max_m": r_max_m, "r_min_m": r_min_m, "n_particles": int(len(x)),
              "n_kept": int(keep.sum()), "n_below_base": int(below.sum()),
              "n_outside_range": int((outside & ~below).sum()),
              "surface": "highest sphere top z + r per square horizontal cell of bin_width_m",
              "min_band_cells": MIN_BAND_CELLS, "min_rise_m": MIN_RISE_DIAMETERS * d_m}
    return _measure(rho[keep], dx[keep], dy[keep], grp, sectors, x[keep, 2] + r[keep],
                    base_z, band, sign, cell, d_m, labels, method, height_band, base_level_dmean)


def measure_cone(centers, radii, axis_xy=(0.0, 0.0), base_z=0.0, sectors=8,
                 band=(0.25, 0.75), bin_width_m=None, r_max_m=None, height_band=HEIGHT_BAND,
                 base_level_dmean=BASE_LEVEL_DMEAN):
    """Angle of a conical heap around the vertical axis through axis_xy (height falls with r).

    centers (N, 3) [m], radii (N,) or scalar [m].  Spheres with centre below base_z (ran off
    the plate) or farther than r_max_m from the axis are ignored.  sectors: azimuthal
    sectors (>= 2), sector k spans azimuth [-180 + k 360/n, -180 + (k+1) 360/n) deg from +x.
    band: (lo, hi) fractions of each sector's slope extent from the toe (0) to the crest (1)
    over which the line is fitted.  bin_width_m: surface cell size (default mean diameter).
    height_band, base_level_dmean: the height_band and height_base conventions (module docstring).
    Raises ValueError on bad input or when fewer than 2 sectors are usable (central_flank)."""
    return _radial("cone", centers, radii, axis_xy, base_z, sectors, band, bin_width_m,
                   r_max_m, None, -1.0, height_band, base_level_dmean)


def measure_crater(centers, radii, axis_xy=(0.0, 0.0), base_z=0.0, sectors=8,
                   band=(0.25, 0.75), bin_width_m=None, r_max_m=None, r_min_m=None,
                   height_band=HEIGHT_BAND, base_level_dmean=BASE_LEVEL_DMEAN):
    """Angle of an inverted cone (drained crater) around the orifice axis (height rises with r).

    As measure_cone; r_min_m skips the orifice (spheres nearer the axis are ignored, as are
    those below base_z, i.e. falling through it).  The toe is where the slope meets the
    floor (or the orifice edge), the crest where it meets the fill level (or r_max_m)."""
    return _radial("crater", centers, radii, axis_xy, base_z, sectors, band, bin_width_m,
                   r_max_m, r_min_m, +1.0, height_band, base_level_dmean)


def measure_wedge(centers, radii, origin, direction, width_axis, base_z=0.0,
                  band=(0.25, 0.75), bin_width_m=None, strips=4, x_range_m=None,
                  rising=True, width_range_m=None, height_band=HEIGHT_BAND,
                  base_level_dmean=BASE_LEVEL_DMEAN):
    """Angle of a planar slope: the box test (slope left inside the box) or a trough side.

    x = (p - origin) . direction (horizontal, from the gate into the box), w = (p - origin) .
    width_axis (horizontal, perpendicular to direction); origin's z, if given, is ignored.
    rising: the surface rises with x (box test, x pointing away from the gate); False: falls.
    x_range_m (lo, hi): keep only this part (e.g. (0, L) drops what slumped out of the box;
    one side of a V trough from a slot orifice: measure each side with its own direction).
    strips (>= 2) equal strips across width_range_m (default: the data's w range) play the
    role of sectors.  Other arguments as in measure_cone."""
    x, r = _particles(centers, radii)
    height_band, base_level_dmean = _conventions_args(height_band, base_level_dmean)
    o = _xy("origin", origin)[:2]
    d = _horizontal_unit("direction", direction)
    wa = _horizontal_unit("width_axis", width_axis)
    if abs(float(d[0] * wa[0] + d[1] * wa[1])) > 1e-6:
        raise ValueError(f"width_axis must be perpendicular to direction, got {width_axis!r}"
                         f" and {direction!r}")
    base_z = _finite("base_z", base_z)
    band = _band(band)
    bin_width_m = _positive_or_none("bin_width_m", bin_width_m)
    strips = _count("strips", strips)
    if not isinstance(rising, (bool, np.bool_)):
        raise ValueError(f"rising must be True or False, got {rising!r}")
    s = (x[:, 0] - o[0]) * d[0] + (x[:, 1] - o[1]) * d[1]
    w = (x[:, 0] - o[0]) * wa[0] + (x[:, 1] - o[1]) * wa[1]
    ranges = {name: _range(name, rng) for name, rng in
              (("x_range_m", x_range_m), ("width_range_m", width_range_m)) if rng is not None}
    below = x[:, 2] < base_z
    outside = np.zeros(len(x), bool)
    if "x_range_m" in ranges:
        lo, hi = ranges["x_range_m"]
        outside |= (s < lo) | (s > hi)
    if "width_range_m" in ranges:
        lo, hi = ranges["width_range_m"]
        outside |= (w < lo) | (w > hi)
    keep = ~below & ~outside
    if not keep.any():
        raise ValueError(f"no particle left: all are below base_z={base_z} m or outside "
                         f"x_range_m/width_range_m ({x_range_m}, {width_range_m})")
    w0, w1 = ranges.get("width_range_m", (float(w[keep].min()), float(w[keep].max())))
    if w1 <= w0:
        raise ValueError("the kept particles have no extent across width_axis: give "
                         "width_range_m or check width_axis")
    d_m = 2.0 * float(r[keep].mean())
    cell = bin_width_m if bin_width_m is not None else d_m
    grp = np.minimum(np.floor((w[keep] - w0) / (w1 - w0) * strips).astype(np.int64),
                     strips - 1)  # w == w1 belongs to the last strip
    step = (w1 - w0) / strips
    labels = [[w0 + k * step, w0 + (k + 1) * step] for k in range(strips)]
    method = {"kind": "wedge", "coordinate": "distance along direction x [m]",
              "groups_name": "strips", "group_range_unit": "width coordinate w [m]",
              "strips": strips, "band": list(band), "bin_width_m": cell,
              "mean_diameter_m": d_m, "origin_xy": o.tolist(), "direction": d.tolist(),
              "width_axis": wa.tolist(), "base_z": base_z, "rising": bool(rising),
              "x_range_m": list(ranges["x_range_m"]) if "x_range_m" in ranges else None,
              "width_range_m": [w0, w1], "n_particles": int(len(x)),
              "n_kept": int(keep.sum()), "n_below_base": int(below.sum()),
              "n_outside_range": int((outside & ~below).sum()),
              "surface": "highest sphere top z + r per square horizontal cell of bin_width_m",
              "min_band_cells": MIN_BAND_CELLS, "min_rise_m": MIN_RISE_DIAMETERS * d_m}
    return _measure(s[keep], s[keep], w[keep], grp, strips, x[keep, 2] + r[keep], base_z,
                    band, 1.0 if rising else -1.0, cell, d_m, labels, method, height_band,
                    base_level_dmean)


# ----------------------------------------------------------------------------- bulk density

def box_region(lo, hi):
    """Axis-aligned box region spec for bulk_density_kg_m3; lo, hi: corners [m]."""
    return {"shape": "box", "lo": lo, "hi": hi}


def cylinder_region(axis_xy, radius_m, z_range_m):
    """Vertical cylinder region spec for bulk_density_kg_m3."""
    return {"shape": "cylinder", "axis_xy": axis_xy, "radius_m": radius_m,
            "z_range_m": z_range_m}


def _below_fraction(t, c, r):
    """Volume fraction of a sphere (centre c, radius r along one axis) with coordinate <= t."""
    u = np.clip((t - c) / r, -1.0, 1.0)
    return (u + 1.0) * (u + 1.0) * (2.0 - u) / 4.0  # spherical cap of height r (1 + u)


def _slab_fraction(a, b, c, r):
    return _below_fraction(b, c, r) - _below_fraction(a, c, r)


def bulk_density_kg_m3(centers, radii, density_kg_m3, region, region_volume_m3=None):
    """Mass of sphere material inside `region` divided by the region's volume [kg/m^3].

    density_kg_m3: particle (solid) density, scalar or per sphere.  region:
      - {"shape": "box", "lo": (x, y, z), "hi": (x, y, z)}           (see box_region)
      - {"shape": "cylinder", "axis_xy": (x, y), "radius_m": R, "z_range_m": (z0, z1)}
      - a callable f(points (N, 3)) -> bool (N,), with region_volume_m3 given.
    Spheres cut by the boundary: box and cylinder end planes by the exact cap volume per axis
    (the volume inside is the product of the per-axis slab fractions: exact for a sphere cut
    by the faces of one axis, approximate for the few spheres on an edge or corner); the
    cylinder wall as a plane tangent to it at the sphere (curvature neglected: error of order
    r/R of those spheres' cut volume).  A callable region counts each sphere by its centre
    (whole or nothing: error of order r/L at the boundary)."""
    x, r = _particles(centers, radii)
    rho_s = np.asarray(density_kg_m3, dtype=float)
    if rho_s.ndim == 0:
        rho_s = np.full(len(x), float(rho_s))
    if rho_s.shape != (len(x),) or not np.all(np.isfinite(rho_s)) or np.any(rho_s <= 0):
        raise ValueError("density_kg_m3 must be > 0, a scalar or one value per sphere")
    vol = 4.0 / 3.0 * math.pi * (r * r * r)
    if callable(region):
        if region_volume_m3 is None:
            raise ValueError("region_volume_m3 is required with a callable region")
        v_reg = _finite("region_volume_m3", region_volume_m3)
        if v_reg <= 0:
            raise ValueError(f"region_volume_m3 must be > 0, got {region_volume_m3!r}")
        inside = np.asarray(region(x.copy()))
        if inside.shape != (len(x),) or inside.dtype != bool:
            raise ValueError(f"region(points) must return a bool array of shape ({len(x)},), "
                             f"got {inside.dtype} {inside.shape}")
        return float((rho_s * vol)[inside].sum() / v_reg)
    if not isinstance(region, dict) or "shape" not in region:
        raise ValueError("region must be a callable or a dict with 'shape': 'box' "
                         "(keys lo, hi) or 'cylinder' (keys axis_xy, radius_m, z_range_m)")
    if region_volume_m3 is not None:
        raise ValueError("region_volume_m3 is only for a callable region (the shape's volume "
                         "is computed)")
    shape = region["shape"]
    keys = {"box": {"shape", "lo", "hi"},
            "cylinder": {"shape", "axis_xy", "radius_m", "z_range_m"}}
    if shape not in keys:
        raise ValueError(f"region['shape'] must be 'box' or 'cylinder', got {shape!r}")
    if set(region) != keys[shape]:
        raise ValueError(f"region of shape {shape!r} needs exactly the keys "
                         f"{sorted(keys[shape])}, got {sorted(region)}")
    if shape == "box":
        lo = np.asarray(region["lo"], dtype=float)
        hi = np.asarray(region["hi"], dtype=float)
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(np.isfinite(lo)) \
                or not np.all(np.isfinite(hi)) or np.any(hi <= lo):
            raise ValueError(f"box region needs lo, hi of 3 finite numbers with hi > lo, got "
                             f"{region['lo']!r}, {region['hi']!r}")
        frac = np.ones(len(x))
        for k in range(3):
            frac *= _slab_fraction(lo[k], hi[k], x[:, k], r)
        v_reg = float(np.prod(hi - lo))
    else:
        axis = _xy("region['axis_xy']", region["axis_xy"])[:2]
        big_r = _finite("region['radius_m']", region["radius_m"])
        z0, z1 = _range("region['z_range_m']", region["z_range_m"])
        if big_r <= 0:
            raise ValueError(f"cylinder region needs radius_m > 0, got {big_r!r}")
        rho = np.sqrt((x[:, 0] - axis[0]) * (x[:, 0] - axis[0]) + (x[:, 1] - axis[1]) * (x[:, 1] - axis[1]))
        cut = (rho + r > big_r) & (rho - r < big_r)
        if np.any(cut & (r > 0.5 * big_r)):
            raise ValueError(f"cylinder radius_m={big_r} is below 2 radii of a sphere it cuts: "
                             f"the tangent-plane cut would be meaningless")
        # Signed distance from the centre to the wall, treated as a plane at the sphere.
        frac = _below_fraction(big_r, rho, r) * _slab_fraction(z0, z1, x[:, 2], r)
        v_reg = math.pi * (big_r * big_r) * (z1 - z0)
    return float((rho_s * vol * frac).sum() / v_reg)


# ----------------------------------------------------------------------------- plot

def plot_profile(result, path, title=""):
    """PNG of every sector's surface points, the fitted lines over their bands, the angle.

    Written atomically (temporary file in the same folder, then os.replace).  Returns path."""
    if not isinstance(result, AngleResult):
        raise ValueError(f"result must be an AngleResult, got {type(result).__name__}")
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise ValueError(f"path's folder does not exist: {folder}")
    # Figure + Agg canvas directly: no pyplot global state, no backend switch for the caller.
    from matplotlib.figure import Figure
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    import matplotlib

    fig = Figure(figsize=(8.0, 5.0), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    n = len(result.profile)
    cmap = matplotlib.colormaps["tab10" if n <= 10 else "viridis"]
    colours = (lambda k: cmap(k)) if n <= 10 else (lambda k: cmap(k / max(n - 1, 1)))
    group = result.method.get("groups_name", "sectors")[:-1]
    for k, p in enumerate(result.profile):
        col = colours(k) if p["used"] else (0.6, 0.6, 0.6)
        c, z = np.asarray(p["coord_m"]), np.asarray(p["surface_z_m"])
        ax.plot(c, z, ".", ms=2.5, color=col, alpha=0.6)
        if p["used"]:
            a, b = p["band_m"]
            ax.plot([a, b], [p["slope"] * a + p["intercept_z_m"],
                             p["slope"] * b + p["intercept_z_m"]], "-", lw=2.0, color=col,
                    label=f"{group} {p['sector']}: {p['angle_deg']:.1f} deg")
        else:
            ax.plot([], [], ".", color=col, label=f"{group} {p['sector']}: unused")
    ax.plot([], [], " ", label=(f"angle {result.angle_deg:.2f} +- {result.spread_deg:.2f} deg "
                                f"({result.sectors_used}/{result.sectors_total} {group}s)"))
    ax.plot([], [], " ", label=f"pooled fit {result.pooled_angle_deg:.2f} deg")
    ax.set_xlabel(result.method.get("coordinate", "coordinate [m]"))
    ax.set_ylabel("surface height z [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    if title:
        ax.set_title(title)
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png")
    return path
