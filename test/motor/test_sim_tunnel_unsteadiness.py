"""The sim tunnel is as imperfect as a real one: its mean speed wanders over minutes and each
reading is noisy (flap_common.wind_unsteadiness, flap_motor.tunnel.SimTunnel)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from flap_common.timeutil import NS
from flap_common.wind_unsteadiness import WindUnsteadiness
from flap_motor.tunnel import SimTunnel

NIGHT_S = 8 * 3600


def night(w: WindUnsteadiness, step_s: float = 1.0) -> np.ndarray:
    t0 = 1_766_000_000 * NS                       # a wall-clock epoch, as the nodes use
    return np.array([w.factor(t0 + int(k * step_s * NS)) for k in range(int(NIGHT_S / step_s))])


def test_the_wander_has_the_rms_asked_for_never_exceeds_its_peak_and_averages_out():
    w = WindUnsteadiness(0.002, seed=3)
    f = night(w)
    dev = f - 1.0
    assert math.sqrt(np.mean(dev ** 2)) == pytest.approx(0.002, rel=0.15)
    assert np.abs(dev).max() <= w.peak_fraction + 1e-12
    assert abs(dev.mean()) < 0.0005                # a wander, not a bias
    # slow: from one second to the next it moves by a tiny part of its range (minutes, not gusts)
    assert np.abs(np.diff(f)).max() < 0.02 * w.peak_fraction


def test_the_same_seed_gives_the_same_air_in_any_process_and_another_seed_other_air():
    a, b, c = WindUnsteadiness(0.002, 5), WindUnsteadiness(0.002, 5), WindUnsteadiness(0.002, 6)
    t = 1_766_000_123_456_789_000
    assert a.factor(t) == b.factor(t)
    assert np.abs(night(a, 60.0) - night(c, 60.0)).max() > 0.001


def test_no_wander_is_exactly_steady_and_a_bad_fraction_is_refused():
    assert set(night(WindUnsteadiness(0.0), 600.0)) == {1.0}
    for bad in (-0.01, 0.2, math.nan):
        with pytest.raises(ValueError, match='wind unsteadiness must be a fraction'):
            WindUnsteadiness(bad)


def test_the_sim_tunnel_reports_the_wandering_air_with_noisy_readings():
    w = WindUnsteadiness(0.002, seed=1)
    t0 = 1_766_000_000 * NS
    tun = SimTunnel(t0, tau_s=2.0, band_mps=0.05, unsteadiness=w, noise_fraction=0.001, seed=2)
    tun.command(t0, 5.0)
    t = t0 + 60 * NS                               # 30 time constants: the lag has settled
    assert tun.speed(t) == pytest.approx(5.0 * w.factor(t), rel=1e-12)
    reads = np.array([tun.read(t).wind_speed_mps for _ in range(4000)])
    assert reads.mean() == pytest.approx(tun.speed(t), abs=5.0 * 0.001 * 4 / math.sqrt(4000))
    assert reads.std() / tun.speed(t) == pytest.approx(0.001, rel=0.1)
    # the fan stopped: no wind at all, whatever the wander or the noise
    tun.command(t, 0.0)
    assert tun.read(t + 120 * NS).wind_speed_mps == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize('setpoint', [2.0, 4.0, 6.0])
def test_the_default_sim_stays_within_the_at_setpoint_band_all_night(setpoint):
    """The node's defaults (wander 0.15 %, noise 0.1 %, band 0.05 m/s): at the paper's speeds
    every reading of a settled fan is within the band all night."""
    w = WindUnsteadiness(0.0015, seed=0)
    t0 = 1_766_000_000 * NS
    tun = SimTunnel(t0, tau_s=2.0, band_mps=0.05, unsteadiness=w, noise_fraction=0.001, seed=0)
    tun.command(t0, setpoint)
    reads = [tun.read(t0 + int((60 + k * 10) * NS)) for k in range(NIGHT_S // 10)]
    out = [r for r in reads if abs(r.wind_speed_mps - setpoint) > 0.05]
    assert not out, f'{len(out)} readings out of the band'
    assert all(r.at_setpoint for r in reads)


def test_at_setpoint_is_the_fans_state_so_a_fast_tunnels_gusts_do_not_clear_it():
    """At 15 m/s (the limit) the air wanders beyond the 0.05 m/s band; a drive still reports
    its fan at the reference, so a SET_WIND is not kept waiting on a gust."""
    w = WindUnsteadiness(0.0015, seed=0)
    t0 = 1_766_000_000 * NS
    tun = SimTunnel(t0, tau_s=2.0, band_mps=0.05, unsteadiness=w, noise_fraction=0.001, seed=0)
    tun.command(t0, 15.0)
    spin_up = [tun.read(t0 + int(k * 0.5 * NS)) for k in range(1, 16)]   # the first 3.75 tau
    assert not any(r.at_setpoint for r in spin_up)
    reads = [tun.read(t0 + int((60 + k * 10) * NS)) for k in range(NIGHT_S // 10)]
    assert max(abs(r.wind_speed_mps - 15.0) for r in reads) > 0.05     # the air does wander out
    assert all(r.at_setpoint for r in reads)
    tun.command(t0 + 60 * NS, 10.0)                                    # a new setpoint clears it
    assert not tun.read(t0 + 61 * NS).at_setpoint
