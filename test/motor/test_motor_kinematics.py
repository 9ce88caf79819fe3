"""Four-bar kinematics checked against an independent loop-closure solution."""
import math

import numpy as np
import pytest

from flap_common import kinematics as k

AMP = math.pi / 6


def rocker_angle_by_loop_closure(crank: float) -> float:
    """Solve |B(psi) - P| = coupler by scanning psi (independent of the closed form)."""
    L = k.FOURBAR_LINKS_MM
    a, b, c, d = L['crank'], L['coupler'], L['rocker'], L['ground']
    P = np.array([a * math.cos(crank), a * math.sin(crank)])
    psi = np.linspace(-math.pi, math.pi, 40001)
    # rocker pivot at (d, 0); psi measured from the direction towards the crank axis (-x)
    B = np.stack([d - c * np.cos(psi), c * np.sin(psi)], axis=1)
    g = np.hypot(B[:, 0] - P[0], B[:, 1] - P[1]) - b
    roots = np.nonzero(np.sign(g[:-1]) != np.sign(g[1:]))[0]
    assert len(roots) == 2, 'a crank-rocker has two assembly configurations'
    # the configuration with the larger rocker angle (the 'open' one the module uses)
    i = roots.max()
    return float(psi[i] - g[i] * (psi[i + 1] - psi[i]) / (g[i + 1] - g[i]))


def _top_of_stroke_crank_angle() -> float:
    """Crank angle of the largest rocker angle, by golden-section on the loop closure."""
    grid = np.linspace(0, 2 * math.pi, 37)
    best = grid[int(np.argmax([rocker_angle_by_loop_closure(x) for x in grid]))]
    lo, hi = best - 0.2, best + 0.2
    for _ in range(40):
        m1, m2 = lo + 0.382 * (hi - lo), lo + 0.618 * (hi - lo)
        if rocker_angle_by_loop_closure(m1) > rocker_angle_by_loop_closure(m2):
            hi = m2
        else:
            lo = m1
    return 0.5 * (lo + hi)


def test_fourbar_matches_independent_loop_closure():
    cranks = np.linspace(0, 2 * math.pi, 73)[:-1]
    psi = np.array([rocker_angle_by_loop_closure(x) for x in cranks])
    assert math.degrees(psi.max() - psi.min()) == pytest.approx(60.0, abs=0.05)
    top = _top_of_stroke_crank_angle()
    phases = np.linspace(0, 2 * math.pi, 61)
    theta = k.theta_fourbar(phases, AMP) / AMP
    errors = []
    for direction in (1.0, -1.0):   # the crank may turn either way; one must match
        ps = np.array([rocker_angle_by_loop_closure(top + direction * p) for p in phases])
        lo, hi = ps.min(), ps.max()
        unit = 2 * (ps - lo) / (hi - lo) - 1
        errors.append(np.abs(unit - theta).max())
    assert min(errors) < 5e-3


def test_fourbar_stroke_shape():
    phases = np.linspace(0, 2 * math.pi, 200001)
    theta = k.theta_fourbar(phases, AMP)
    assert theta[0] == pytest.approx(AMP, abs=1e-12)
    assert theta.max() == pytest.approx(AMP, abs=1e-9)
    assert theta.min() == pytest.approx(-AMP, abs=1e-8)
    bottom = phases[np.argmin(theta)]
    assert bottom == pytest.approx(k.FOURBAR_BOTTOM_PHASE, abs=1e-4)
    assert 181 < math.degrees(bottom) < 188, 'small asymmetry: downstroke a little longer'
    deviation = np.abs(theta - k.theta_sinusoid(phases, AMP)).max()
    assert math.radians(1) < deviation < math.radians(8), 'close to, not equal to, a cosine'
    down = theta[: np.argmin(theta)]
    assert np.all(np.diff(down) <= 1e-12), 'downstroke is monotonic'


@pytest.mark.parametrize('kin', k.KINEMATICS)
def test_midstroke_phases_are_theta_zero(kin):
    for p in k.midstroke_phases(kin):
        assert float(k.theta_of_phase(p, AMP, kin)) == pytest.approx(0.0, abs=1e-9)


def test_unknown_kinematics_refused():
    with pytest.raises(ValueError, match='unknown kinematics'):
        k.theta_of_phase(0.0, AMP, 'cosine')
