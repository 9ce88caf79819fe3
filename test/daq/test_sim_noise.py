"""The sim's optional noise (issue 27): cycle-to-cycle aerodynamic variation and mains pickup."""
import math

import numpy as np
import pytest

from flap_daq.sim_rig import NOISY, RigPhysics, RigState, SimNoise


def state(n_cycles, f=4.0, per=100, u=4.0, pitch=0.1):
    phase = np.arange(n_cycles * per) * 2 * np.pi / per
    th = 0.6 * np.sin(phase)
    w = 2 * np.pi * f
    n = phase.size
    return RigState(theta=th, theta_dot=0.6 * w * np.cos(phase), theta_ddot=-0.6 * w * w * np.sin(phase),
                    phase=phase, frequency_hz=np.full(n, f), pitch=np.full(n, pitch),
                    wind_mps=np.full(n, u), rho=np.full(n, 1.2))


def test_default_adds_nothing():
    s = state(20)
    plain, quiet = RigPhysics(seed=3), RigPhysics(seed=3, extra_noise=SimNoise())
    assert np.array_equal(plain.loads(s, True, 'tail'), quiet.loads(s, True, 'tail'))
    t = np.arange(100) * 1e-3
    assert not np.any(plain.mains(t))


def test_cycle_variation_has_the_stated_level_and_correlation():
    s = state(4000, per=40)
    quiet = RigPhysics(seed=1).wing_aero(s)[:, 4].reshape(4000, 40).mean(1)
    noisy_p = RigPhysics(seed=1, extra_noise=NOISY)
    noisy = noisy_p.loads(s, True, 'half') - RigPhysics(seed=1).loads(s, True, 'half')
    rel = noisy[:, 4].reshape(4000, 40).mean(1) / quiet          # = e_k for each wingbeat
    assert rel.std() == pytest.approx(NOISY.aero_cycle_sigma, rel=0.08)
    d = rel - rel.mean()
    assert (d[1:] @ d[:-1]) / (d @ d) == pytest.approx(NOISY.aero_cycle_rho, abs=0.05)
    # the same wingbeat keeps its value (a reproducible seed, blocks of any length)
    again = noisy_p.cycle_variation(np.array([5, 5, 3999]))
    assert again[0] == again[1] == pytest.approx(rel[5], rel=1e-9)


def test_mains_is_a_line_that_whole_periods_average_away():
    p = RigPhysics(seed=2, extra_noise=NOISY)
    t = np.arange(1000) * 1e-3                                  # 60 whole periods at 60 Hz
    m = p.mains(t)
    assert np.abs(m.mean(axis=0)).max() < 1e-12
    assert m[:, 4].std() * math.sqrt(2) == pytest.approx(NOISY.mains_amp[4], rel=0.01)
