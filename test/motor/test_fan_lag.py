"""flap_common.fan_lag: the first-order law both simulated fans follow, against its closed form."""
from __future__ import annotations

import math

import pytest

from flap_common.fan_lag import FanLag
from flap_common.timeutil import NS
from flap_daq.backends.sim import SimBackend
from flap_motor.tunnel import SimTunnel
from flap_common.wind_unsteadiness import WindUnsteadiness


def test_a_step_reaches_one_minus_1_over_e_after_one_time_constant():
    lag = FanLag(tau_s=4.0, t_ns=10 * NS)
    lag.command(10 * NS, 6.0)
    assert lag.speed(10 * NS) == 0.0
    assert lag.speed(14 * NS) == pytest.approx(6.0 * (1 - math.exp(-1)), rel=1e-12)
    assert lag.speed(10 * NS + 40 * NS) == pytest.approx(6.0, abs=6.0 * math.exp(-10) * 1.01)
    assert lag.speed(5 * NS) == 0.0            # before the command: the speed of its moment


def test_a_new_setpoint_starts_from_the_speed_reached_so_the_speed_is_continuous():
    lag = FanLag(tau_s=2.0)
    lag.command(0, 8.0)
    u2 = 8.0 * (1 - math.exp(-1))               # at t = tau
    lag.command(2 * NS, 2.0)
    assert lag.speed(2 * NS) == pytest.approx(u2, rel=1e-12)
    assert lag.speed(4 * NS) == pytest.approx(2.0 + (u2 - 2.0) * math.exp(-1), rel=1e-12)
    assert lag.setpoint == 2.0


@pytest.mark.parametrize('tau', [0.0, -1.0, math.nan, math.inf])
def test_a_time_constant_that_is_not_positive_and_finite_is_refused(tau):
    with pytest.raises(ValueError, match='fan time constant must be > 0 s'):
        FanLag(tau)


def test_the_sim_tunnel_and_the_sim_daqs_pitot_fan_follow_the_same_law():
    steady = WindUnsteadiness(rms_fraction=0.0)
    tunnel = SimTunnel(0, tau_s=2.0, band_mps=0.05, unsteadiness=steady)
    tunnel.command(NS, 5.0)
    daq = SimBackend(9000.0, 100.0, wind_unsteadiness=steady)
    daq.set_tunnel(math.nan, 1.2, setpoint_mps=5.0, t_ns=NS)
    expected = 5.0 * (1 - math.exp(-1.5))
    assert tunnel.speed(4 * NS) == pytest.approx(expected, rel=1e-12)
    assert daq._fan_speed(4 * NS) == pytest.approx(expected, rel=1e-12)
