"""Sim rig physics against numbers derived by hand (thin airfoil, rigid-body inertia, statics)."""
import math

import numpy as np
import pytest

from flap_common.rig import Rig
from flap_daq.backends.sim import SimBackend, WingSample
from flap_daq.sim_rig import BODIES, RigPhysics, RigState

RIG = Rig()
RHO = 1.2


def state(alpha, f, U, n=720):
    ph = np.linspace(0, 2 * np.pi, n, endpoint=False)
    w = 2 * np.pi * f
    tm = RIG.amplitude_rad
    th = tm * np.cos(ph) if f else np.zeros(n)
    return RigState(th, -tm * w * np.sin(ph), -tm * w * w * np.cos(ph), ph, np.full(n, f),
                    np.full(n, alpha), np.full(n, U), np.full(n, RHO))


def cm_le(p, alpha, f, U):
    w = p.wing_aero(state(alpha, f, U)).mean(axis=0)
    m_le = -w[4] - RIG.le_offset_m * w[2]           # DESIGN.md: M = -Ty, M_LE = M - le Fz
    return m_le / (0.5 * RHO * U * U * RIG.wing_area_m2 * RIG.chord_m)


def slope_per_deg(p, f, U):
    a = np.radians(np.linspace(-16, 16, 9))
    return np.polyfit(np.degrees(a), [cm_le(p, x, f, U) for x in a], 1)[0]


def test_gliding_moment_slope_is_thin_airfoil():
    # thin airfoil: C_M_LE = -C_L / 4 = -(pi / 2) alpha -> -0.0274 per degree
    p = RigPhysics(RIG)
    small = math.radians(2)
    assert cm_le(p, small, 0, 4.0) / small == pytest.approx(-math.pi / 2, rel=0.03)
    assert slope_per_deg(p, 0, 4.0) == pytest.approx(-math.pi / 2 * math.pi / 180, rel=0.06)


def test_gliding_lift_in_wind_axes():
    p = RigPhysics(RIG)
    a = math.radians(4)
    w = p.wing_aero(state(a, 0, 5.0)).mean(axis=0)
    lift = w[0] * math.sin(a) + w[2] * math.cos(a)
    drag = w[2] * math.sin(a) - w[0] * math.cos(a)
    q_s = 0.5 * RHO * 25 * RIG.wing_area_m2
    assert lift / q_s == pytest.approx(2 * math.pi * a, rel=0.02)
    assert 0 < drag / q_s < 0.1


def test_flapping_steepens_the_slope_like_the_paper():
    p = RigPhysics(RIG)
    slopes = {f: slope_per_deg(p, f, 4.0) for f in (0, 2, 3, 4, 5)}
    assert all(s < 0 for s in slopes.values())
    assert slopes[5] < slopes[4] < slopes[3] < slopes[2]       # grows in magnitude with St
    assert slopes[5] < 1.2 * slopes[0]                          # St 0.39: clearly steeper
    st5 = RIG.strouhal(5, 4.0)
    paper = -0.087 * st5 ** 1.66 - 0.027                        # paper's fit to its data
    assert slopes[5] == pytest.approx(paper, rel=0.35)


def test_wing_inertia_peak_and_zero_mean():
    p = RigPhysics(RIG)
    f = 4.0
    s = state(0.0, f, 0.0)
    w = p.wing_inertia_and_weight(s)
    weight = -2 * 0.010 * 9.80665
    assert w[:, 2].mean() == pytest.approx(weight, abs=1e-3)
    r_cm = 0.143   # the lab's measured wing centre of mass radius (sim_rig default)
    # independent: F_z = -2 m z'' with z(t) = r_cm sin(theta_m cos(omega t)), by finite differences
    t = np.linspace(0, 1 / f, 720, endpoint=False)
    h = 1e-5
    def z(tt):
        return r_cm * np.sin(RIG.amplitude_rad * np.cos(2 * np.pi * f * tt))
    zdd = (z(t + h) - 2 * z(t) + z(t - h)) / h ** 2
    np.testing.assert_allclose(w[:, 2] - weight, -2 * 0.010 * zdd, atol=2e-4)
    assert np.abs(w[:, 2] - weight).max() > 0.7                 # ~0.8 N: inertia dwarfs aero


def test_body_only_statics_and_config_dependence():
    p = RigPhysics(RIG)
    s = state(0.0, 0, 0.0, n=4)
    half = p.loads(s, wings_attached=False, body_config='half')
    assert half[0, 2] == pytest.approx(-BODIES['half'].mass_kg * 9.80665)
    wind = state(math.radians(10), 0, 5.0, n=4)
    m = {c: p.body(wind, c)[0, 4] for c in ('half', 'full', 'tail')}
    assert len({round(v, 6) for v in m.values()}) == 3
    with pytest.raises(ValueError, match='body_config'):
        p.loads(s, False, 'wingless')


def test_deterministic_for_a_seed_and_noise_level():
    a = RigPhysics(RIG, seed=3)
    b = RigPhysics(RIG, seed=3)
    s = state(0.0, 0, 0.0, n=5000)
    t = np.linspace(0, 10, 5000)
    x, y = a.measure(s, t, True, 'half'), b.measure(s, t, True, 'half')
    assert np.array_equal(x, y)
    assert not np.array_equal(x, RigPhysics(RIG, seed=4).measure(s, t, True, 'half'))
    np.testing.assert_allclose(x.std(axis=0), a.noise_sigma, rtol=0.1)


def test_drift_grows_so_taring_matters():
    p = RigPhysics(RIG, seed=1)
    d = p.drift(np.array([0.0, 600.0]))
    assert np.all(np.abs(d[1] - d[0])[:3] > 1e-3)


def test_sim_phase_extrapolates_from_the_latest_wing_state():
    """Top of stroke (phase 0 mod 2 pi, theta = +theta_m) where the motor's phase says."""
    clock = [0]
    sim = SimBackend(9000, 10, clock_ns=lambda: clock[0])
    sim.start()
    t_state = 1_000_000_000
    sim.add_wing_state(WingSample(t_state, 0.3, 2.0, 0.5, RIG.amplitude_rad, 'sinusoid', 0.1))
    t = np.array([t_state, t_state + 400_000_000, t_state + 1_000_000_000])
    theta, dth, ddth, phase, freq, pitch = sim.wing_kinematics(t)
    dt = (t - t_state) / 1e9
    expect = 0.3 + 2 * np.pi * (2.0 * dt + 0.25 * dt ** 2)
    np.testing.assert_allclose(phase, expect)
    np.testing.assert_allclose(theta, RIG.amplitude_rad * np.cos(expect))
    np.testing.assert_allclose(freq, 2.0 + 0.5 * dt)
    w = 2 * np.pi * freq
    np.testing.assert_allclose(dth, -RIG.amplitude_rad * np.sin(expect) * w, rtol=1e-5)
    assert np.all(pitch == 0.1)
    # a newer state takes over for samples after its stamp only
    sim.add_wing_state(WingSample(t_state + 500_000_000, 1.0, 3.0, 0.0, RIG.amplitude_rad, 'sinusoid', 0.2))
    _, _, _, phase2, _, pitch2 = sim.wing_kinematics(t)
    assert phase2[1] == pytest.approx(expect[1])
    assert phase2[2] == pytest.approx(1.0 + 2 * np.pi * 3.0 * 0.5)
    assert list(pitch2) == [0.1, 0.1, 0.2]


def test_tail_amplifies_the_body_subtracted_slope():
    """Wings-on minus wings-off (body subtraction) is steeper with the tail, more so at high f."""
    p = RigPhysics(RIG)

    def subtracted_slope(config, f, U=4.0):
        a = np.radians(np.linspace(-16, 16, 9))
        cms = []
        for x in a:
            s = state(x, f, U)
            on = p.loads(s, True, config).mean(axis=0)
            off = p.loads(s, False, config).mean(axis=0)
            d = on - off
            cms.append((-d[4] - RIG.le_offset_m * d[2]) / (0.5 * RHO * U * U * RIG.wing_area_m2 * RIG.chord_m))
        return np.polyfit(np.degrees(a), cms, 1)[0]

    assert subtracted_slope('tail', 0) == pytest.approx(subtracted_slope('half', 0), abs=1e-4)
    gap5 = subtracted_slope('tail', 5) - subtracted_slope('half', 5)
    gap2 = subtracted_slope('tail', 2) - subtracted_slope('half', 2)
    assert gap5 < gap2 < 0
