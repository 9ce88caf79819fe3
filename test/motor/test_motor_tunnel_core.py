"""Tunnel backends and air density without ROS."""
import math

import pytest

from flap_motor.tunnel import ManualTunnel, SimTunnel, air_density

NS = 1_000_000_000


def test_air_density_ideal_gas():
    # sea-level standard atmosphere: 1.225 kg/m^3 at 288.15 K, 101325 Pa
    assert air_density(288.15, 101325.0) == pytest.approx(1.225, abs=5e-4)
    assert air_density(293.15, 100000.0) == pytest.approx(100000.0 / (287.05 * 293.15))
    with pytest.raises(ValueError, match='kelvin'):
        air_density(-5.0, 101325.0)
    with pytest.raises(ValueError, match='pascal'):
        air_density(293.0, math.nan)


def test_sim_tunnel_first_order_spin_up():
    tun = SimTunnel(0, tau_s=2.0, band_mps=0.05)
    tun.command(0, 4.0)
    assert tun.speed(2 * NS) == pytest.approx(4.0 * (1 - math.exp(-1)))
    assert not tun.read(2 * NS).at_setpoint
    assert tun.read(20 * NS).at_setpoint
    tun.command(20 * NS, 1.0)        # spin down from where it is
    assert tun.speed(22 * NS) == pytest.approx(1.0 + (tun.speed(20 * NS) - 1.0) * math.exp(-1))


def test_manual_tunnel_waits_for_the_operator():
    tun = ManualTunnel()
    tun.command(0, 3.0)
    r = tun.read(1)
    assert r.wind_speed_mps == 0.0 and not r.at_setpoint and r.waiting_for_operator
    assert '3.00 m/s' in tun.prompt() and '/tunnel/confirm' in tun.prompt()
    assert 'confirmed' in tun.confirm(2)
    r = tun.read(3)
    assert r.wind_speed_mps == 3.0 and r.at_setpoint and not r.waiting_for_operator
    assert 'nothing to confirm' in tun.confirm(4)
