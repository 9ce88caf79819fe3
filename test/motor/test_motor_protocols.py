"""Every backend kind declares its interface completely: each pitch arm and wingbeat backend
has every member of its Protocol, each tunnel fan of TunnelFan, each DAQ backend of the
abstract Backend (callers never probe with getattr)."""
import inspect
import math

import pytest

from flap_motor.backends.base import MotorBackend, PitchArm
from flap_motor.backends.galil import GalilMotor
from flap_motor.backends.pitch_akd import AkdPitchArm
from flap_motor.backends.pitch_galil import GalilPitchAxis
from flap_motor.backends.pitch_manual import ManualPitchArm
from flap_motor.backends.sim_motor import SimMotor
from flap_motor.backends.sim_pitch import SimPitchArm
from flap_motor.tunnel import ManualTunnel, SimTunnel, TunnelFan
from flap_daq.backend import Backend as DaqBackend
from flap_daq.backends.netft import NetFTBackend
from flap_daq.backends.nidaqmx_backend import NidaqmxBackend
from flap_daq.backends.sim import SimBackend


def members(proto):
    methods = {n for n, v in vars(proto).items() if inspect.isfunction(v) and not n.startswith('_')}
    return methods, set(proto.__annotations__)


@pytest.mark.parametrize('cls', [SimPitchArm, ManualPitchArm, GalilPitchAxis, AkdPitchArm])
def test_every_pitch_arm_has_every_method_of_the_protocol(cls):
    methods, _attrs = members(PitchArm)
    assert {'hold', 'prompts', 'confirm', 'close', 'update'} <= methods | _attrs
    missing = {m for m in methods if not callable(getattr(cls, m, None))}
    assert not missing, f'{cls.__name__} lacks {missing}'


@pytest.mark.parametrize('arm', [SimPitchArm(0, 0.1, 0.0), ManualPitchArm()])
def test_constructible_arms_have_every_attribute_and_refuse_or_take_a_confirmation(arm):
    _methods, attrs = members(PitchArm)
    assert not {a for a in attrs if not hasattr(arm, a)}
    if isinstance(arm, SimPitchArm):
        with pytest.raises(RuntimeError, match='only the manual pitch arm'):
            arm.confirm(0)
    arm.close()


@pytest.mark.parametrize('cls', [SimMotor, GalilMotor])
def test_every_motor_backend_has_every_method_of_the_protocol(cls):
    methods, _attrs = members(MotorBackend)
    assert 'quantised_rate' in methods
    missing = {m for m in methods if not callable(getattr(cls, m, None))}
    assert not missing, f'{cls.__name__} lacks {missing}'


def test_sim_motor_has_every_attribute():
    m = SimMotor(0, 'fourbar', SimPitchArm(0, 0.1, 0.0))
    _methods, attrs = members(MotorBackend)
    assert not {a for a in attrs if not hasattr(m, a)}
    assert m.lease_s == 0.0 and m.quantised_rate(2.0) == 2.0
    assert math.isfinite(m.poll(0).pitch_rad)


@pytest.mark.parametrize('fan', [SimTunnel(0, 1.0, 0.05), ManualTunnel()])
def test_every_tunnel_fan_has_every_member_of_the_protocol(fan):
    methods, attrs = members(TunnelFan)
    assert {'command', 'read', 'confirm'} <= methods and {'setpoint', 'pending'} <= attrs
    assert not {m for m in methods if not callable(getattr(fan, m, None))}
    assert not {a for a in attrs if not hasattr(fan, a)}
    fan.command(0, 2.0)
    assert fan.read(0).setpoint_mps == 2.0
    assert fan.pending == isinstance(fan, ManualTunnel)


@pytest.mark.parametrize('cls', [SimBackend, NetFTBackend, NidaqmxBackend])
def test_every_daq_backend_implements_the_abstract_backend(cls):
    assert issubclass(cls, DaqBackend) and not getattr(cls, '__abstractmethods__', set())
