"""A short Modbus reply (fewer registers than asked for) is a device fault naming the read,
never an IndexError that ends the node (issue 24: tunnel_node exited on one). Both drives are
talked to through a proxy that cuts their emulators' replies short."""
import time

import pytest

from abb_emulator import AbbDriveEmulator
from akd_emulator import AkdEmulator
from modbus_short_reply import ShortReplyProxy

from flap_motor.backends.abb_fan import AbbConfig, AbbFan, FanError
from flap_motor.backends.pitch_akd import AkdConfig, AkdError, AkdPitchArm

OFFSET = 52238083
CPD = 16 * 29850.74


def test_a_short_abb_reply_is_a_fan_error():
    with AbbDriveEmulator() as drive, ShortReplyProxy(drive.port) as proxy:
        fan = AbbFan(AbbConfig(host='127.0.0.1', port=proxy.port, unit_id=1, accel_time_s=1.0,
                               decel_time_s=1.0, max_rpm=500.0, step_s=0.1, start_timeout_s=10.0,
                               timeout_s=0.5))
        try:
            fan.connect(time.monotonic_ns())
            fan.poll(time.monotonic_ns())            # whole replies: fine
            proxy.short = True
            with pytest.raises(FanError, match=r'answered 0 register\(s\) instead of 1'):
                fan.poll(time.monotonic_ns())        # the status word: 1 register asked, 0 back
            assert proxy.cut >= 1
        finally:
            fan.close()


def test_a_short_abb_reply_at_connect_is_a_fan_error():
    with AbbDriveEmulator() as drive, ShortReplyProxy(drive.port) as proxy:
        proxy.short = True
        fan = AbbFan(AbbConfig(host='127.0.0.1', port=proxy.port, unit_id=1, timeout_s=0.5))
        try:
            with pytest.raises(FanError, match='broken reply'):
                fan.connect(time.monotonic_ns())
        finally:
            fan.close()


def test_a_short_akd_reply_is_a_pitch_fault():
    emu = AkdEmulator(position_counts=-OFFSET + int(round(2.0 * CPD)))
    try:
        with ShortReplyProxy(emu.port) as proxy:
            arm = AkdPitchArm(AkdConfig(host='127.0.0.1', port=proxy.port), settle_s=0.2,
                              t_ns=time.monotonic_ns())
            proxy.short = True
            fault = ''
            deadline = time.monotonic() + 10
            while not fault and time.monotonic() < deadline:
                fault = arm.update(time.monotonic_ns())
                time.sleep(0.02)
            assert 'instead of 2' in fault and 'broken reply' in fault, fault
            with pytest.raises(AkdError, match='broken reply'):
                AkdPitchArm(AkdConfig(host='127.0.0.1', port=proxy.port), settle_s=0.2,
                            t_ns=time.monotonic_ns())
    finally:
        emu.close()
