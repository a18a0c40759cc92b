"""The dashpot stability bound of yadeext/timestep.py against direct leapfrog integration."""
import math

import numpy as np
import pytest

from yadeext import repose, timestep


def _leapfrog_grows(omega, zeta, dt, steps=4000):
    """Integrate x'' = -w^2 x - 2 zeta w v_half (force from the mid-step velocity, as the engines)."""
    x, v = 1.0, 0.0
    xs = []
    for _ in range(steps):
        v += dt * (-omega ** 2 * x - 2 * zeta * omega * v)
        x += dt * v
        xs.append(abs(x))
        if abs(x) > 1e6:
            return True
    # growing: the last quarter's amplitude well above the first quarter's (an undamped stable
    # leapfrog orbit keeps a bounded, if elongated, amplitude)
    q = steps // 4
    return max(xs[-q:]) > 10 * max(xs[:q])


@pytest.mark.parametrize("zeta", [0.0, 0.3, 0.54, 1.0, 1.134, 2.12])
def test_bound_separates_stable_from_unstable_steps(zeta):
    omega = 1.0
    dt_max = timestep.leapfrog_damped_limit(omega, zeta)
    assert not _leapfrog_grows(omega, zeta, 0.98 * dt_max)
    assert _leapfrog_grows(omega, zeta, 1.03 * dt_max)


def test_yade_mapping_with_table5_wall_restitution_needs_a_smaller_step():
    """The case seen in the cylinder-lift fill: hematite (r = 10 mm, Table 2) on steel with e = 0.1
    and YADE's Thornton mapping: the dashpot limit is below 0.2 T_R; EDEM's mapping of the same e
    (half the coefficient) is not; e = 0.3 is safe with either."""
    t_r = repose.rayleigh_time_s(0.01, 2600, 0.24e9, 0.3)
    lim = lambda e, m: timestep.damping_time_step_limit(0.01, 2600, 0.24e9, 0.3, e, m, E2=100e9, nu2=0.3,
                                                         wall=True)
    assert lim(0.1, "yade") < 0.2 * t_r < lim(0.1, "edem")
    assert lim(0.3, "yade") > 0.2 * t_r and lim(0.3, "edem") > 0.2 * t_r
    # zeta: YADE's betan(0.1) = 1.1343 (references.md), EDEM's sqrt(5/6)|ln e|/sqrt(ln^2 e + pi^2)
    assert timestep.damping_ratio(0.1, "yade") == pytest.approx(1.1343, abs=1e-4)
    L = math.log(0.1)
    assert timestep.damping_ratio(0.1, "edem") == pytest.approx(math.sqrt(5 / 6) * abs(L) / math.hypot(L, math.pi))
    with pytest.raises(ValueError, match="damping model"):
        timestep.damping_ratio(0.3, "tsuji")
