"""docs/coming_from_edem_rocky.md (issue 18, item 5): every worked conversion on the page recomputed
from the page's inputs (the friable hematite card's E, nu and density, a 25 mm d50 sphere) with the
conversion functions the export uses (yadeext.calibration.export_tables) or, where the export has none,
the formula the page itself writes beside the number; each printed number must agree to the digits it
shows. And its units table (section 7) names every field a material card, a pair card (both kinds of
set, the adhesion block) and a test file's interaction entry takes. No simulation: well under a
second."""
import math
import os
import re

import pytest

from yadeext.calibration import export_tables as tables
from yadeext.lab import materials as M
from yadeext.description import scene_description as sd
from yadeext import models

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PAGE = os.path.join(ROOT, "docs", "coming_from_edem_rocky.md")
NUM = r"([0-9]+(?:\.[0-9]+)?)"


@pytest.fixture(scope="module")
def page():
    with open(PAGE, encoding="utf-8") as f:
        return f.read()


def _printed(page, pattern):
    """The numbers the page prints where ``pattern`` (a regex with NUM groups) matches, exactly once."""
    hits = re.findall(pattern, page)
    assert len(hits) == 1, "%s: %r matches %d times (the page changed?)" % (PAGE, pattern, len(hits))
    return hits[0] if isinstance(hits[0], tuple) else (hits[0],)


def _agrees(printed, value):
    """``value`` rounds to the printed number at the printed number of decimals."""
    decimals = len(printed.split(".")[1]) if "." in printed else 0
    return abs(float(printed) - value) <= 0.5 * 10.0 ** -decimals * (1 + 1e-9)


def _inputs():
    card = M.load_material("hematite_friable")
    E, nu, rho = card.young_modulus_Pa, card.poisson_ratio, card.density_kg_m3
    d = 0.025                                    # the page's d50 sphere
    E_star = tables.effective_modulus_Pa(E, nu, E, nu)
    R_star = d / 4.0                             # two equal spheres
    delta, F = tables.weight_overlap_m(d, rho, E_star, R_star)
    return dict(E=E, nu=nu, rho=rho, d=d, r=d / 2, E_star=E_star, R_star=R_star, delta=delta, F=F,
                m=rho * math.pi * d ** 3 / 6.0)


def _cases():
    v = _inputs()
    k_n = v["F"] / v["delta"]                    # the secant stiffness the export's k_r uses
    w = 2 * 0.05                                 # JKR: gamma = 0.05 J/m^2 per surface
    dc = 0.75 * (math.pi ** 2 * w ** 2 * v["R_star"] / v["E_star"] ** 2) ** (1 / 3)
    k_lin = v["E"] * v["d"] / 2                  # Rocky's K_nl = E L per particle, two in series
    return [
        ("the inputs", r"ρ = 2600 kg/m³, and a d50 sphere of 25 mm \(r = 12.5 mm, m = " + NUM + r" g, weight "
         + NUM + r" N\)", (1e3 * v["m"], v["F"])),
        ("E*", r"E\* = E/\(2\(1−ν²\)\) = " + NUM + r" GPa", (v["E_star"] / 1e9,)),
        ("G from E", r"give G = 0\.24/2\.6 = \*\*" + NUM + r" GPa\*\*", (tables.shear_modulus_Pa(v["E"], v["nu"]) / 1e9,)),
        ("G of steel", r"For steel, E = 100 GPa gives G = " + NUM + r" GPa", (tables.shear_modulus_Pa(100e9, 0.3) / 1e9,)),
        ("E if 0.24 GPa was G", r"then E = 2G\(1\+ν\) = \*\*" + NUM + r" GPa\*\*", (2 * 0.24 * (1 + v["nu"]),)),
        ("the overlap ratio", r"2\.6\^\(−2/3\) = " + NUM, (2.6 ** (-2 / 3),)),
        ("the time-step ratio", r"1/√2\.6 = " + NUM, (1 / math.sqrt(2.6),)),
        ("type A torque", r"type A gives 0\.3 × 0\.209 × 0\.0125 = \*\*" + NUM + r"·10⁻⁴ N·m\*\*",
         (0.3 * v["F"] * v["r"] / 1e-4,)),
        ("model C cap", r"model C's cap is\s+0\.3 × 0\.209 × 0\.00625 = \*\*" + NUM + r"·10⁻⁴ N·m\*\*",
         (0.3 * v["F"] * v["R_star"] / 1e-4,)),
        ("weight overlap and secant k_n", r"\(δ = " + NUM + r" µm, secant k_n = F/δ = " + NUM + r"·10⁴ N/m\)",
         (1e6 * v["delta"], k_n / 1e4)),
        ("EPSD k_r", r"\(6\.25 mm\)² =\s+\*\*" + NUM + r" N·m/rad\*\*", (2.25 * k_n * 0.3 ** 2 * v["R_star"] ** 2,)),
        ("EPSD k_r, tangent k_n", r"A tangent k_n would give " + NUM + r" N·m/rad",
         (1.5 * 2.25 * k_n * 0.3 ** 2 * v["R_star"] ** 2,)),
        ("JKR pull-off", r"3π × 0\.05 × 0\.00625 = \*\*" + NUM + r" mN\*\* \(" + NUM + r" % of one sphere's weight\)",
         (1e3 * 3 * math.pi * 0.05 * v["R_star"], 100 * 3 * math.pi * 0.05 * v["R_star"] / v["F"])),
        ("JKR break", r"= −" + NUM + r" µm, with a force of\s+\(5/6\)πwR\* = \*\*" + NUM + r" mN\*\*",
         (1e6 * dc, 1e3 * 5 / 6 * math.pi * w * v["R_star"])),
        ("EDEM's printed pull-off", r"The number printed on EDEM's help page would give " + NUM + " mN",
         (1e3 * 1.5 * math.pi * 0.05 * v["R_star"],)),
        ("Rocky's stiffness ratio", r"2\(1−ν\)/\(2−ν\) = \*\*" + NUM + r"\*\*",
         (tables.tangential_stiffness_ratio(v["E"], v["nu"], v["E"], v["nu"]),)),
        ("Hertz vs linear overlap", r"δ = \(3F/\(4E\*√R\*\)\)\^\{2/3\} = \*\*" + NUM + r" µm\*\* \(" + NUM + r" % of r\)",
         (1e6 * v["delta"], 100 * v["delta"] / v["r"])),
        ("the linear spring", r"would give \*\*" + NUM + r" µm\*\*, " + NUM + r" times smaller",
         (1e6 * v["F"] / k_lin, v["delta"] / (v["F"] / k_lin))),
        ("constant adhesion", r"0\.2 × 0\.209 N = \*\*" + NUM + r" mN\*\*", (1e3 * 0.2 * v["F"],)),
        ("JKR reach", r"reaches only δ_c = " + NUM + r" µm", (1e6 * dc,)),
        ("adhesive distances over d50", r"d_a = 1 mm for hematite–hematite, " + NUM + r" % of d50, and 10 mm for\s+"
         r"hematite–steel, " + NUM + r" % of d50", (100 * 1e-3 / v["d"], 100 * 10e-3 / v["d"])),
        ("H/R", r"reads atan\(0\.10/0\.15\) = \*\*" + NUM + r"°\*\*", (math.degrees(math.atan(0.10 / 0.15)),)),
        ("G in the units table", r"2\.4e8 Pa → G = " + NUM + r"e7 Pa", (tables.shear_modulus_Pa(v["E"], v["nu"]) / 1e7,)),
    ]


CASES = _cases()


@pytest.mark.parametrize("what,pattern,values", CASES, ids=[c[0] for c in CASES])
def test_every_worked_conversion_is_what_the_conversion_gives(page, what, pattern, values):
    printed = _printed(page, pattern)
    assert len(printed) == len(values)
    for p, v in zip(printed, values):
        assert _agrees(p, v), "%s: the page prints %s, the conversion gives %.6g" % (what, p, v)


def _units_table(page):
    sec = page[page.index("## 7. Units of every card and test field"):page.index("## What `yadeext export` writes")]
    return [ln for ln in sec.splitlines() if ln.startswith("| ") and not ln.startswith("| field")]


def test_the_units_table_names_every_card_and_interaction_field(page):
    """Every field of a material card, of both kinds of pair-card set (with the rolling model's
    parameters and the adhesion block's keys) and of a test's interaction entry has a row, with a unit."""
    rows = _units_table(page)
    named = set(re.findall(r"`([A-Za-z0-9_.*]+)`", " ".join(r.split("|")[1] for r in rows)))
    fields = set(M._PROPERTY_FIELDS) | {"psd.sizes_mm", "psd.passing_percent", "chemistry.values"}
    fields |= set(M._SET_FIELDS) | set(M._GENERIC_FIELDS) | set(M._ROLLING_KEYS)
    for model in models.ADHESION.names:
        fields |= {"adhesion." + k for k in sd._block_keys(model)}

    def has_row(f):
        # `friction_dynamic` or `interaction.*.friction_dynamic`; `adhesion.model`, `psd.sizes_mm` as written
        return any(n == f or n.endswith("." + f) or ("." not in f and n.split(".")[-1] == f) for n in named)
    missing = sorted(f for f in fields if not has_row(f))
    assert not missing, "%s, section 7: no row for %s" % (PAGE, missing)
    for r in rows:
        cells = [c.strip() for c in r.split("|")[1:-1]]
        assert len(cells) == 5 and cells[1], "a row without a unit: %s" % r
