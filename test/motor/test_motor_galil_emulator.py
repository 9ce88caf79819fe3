"""The Galil emulator itself behaves as the DMC-40x0 command reference says (so the backend
tests against it mean something): quantised AC/DC, the refusals and their TC1 codes, stepper
TD vs TP, and the KS step-smoothing delay."""
import socket
import time

import pytest

from galil_emulator import GalilEmulator
from rosproc import wait_for

from flap_motor.backends.galil_client import GalilClient, GalilError


@pytest.fixture
def rig():
    emu = GalilEmulator(motor_types={'B': -2})
    client = GalilClient('127.0.0.1', emu.port, timeout_s=2.0)
    yield emu, client
    client.close()
    emu.close()


def refused_code(client, cmd):
    with pytest.raises(GalilError) as info:
        client.command(cmd)
    return info.value.code


def test_accel_rounded_down_to_1024_and_small_values_refused(rig):
    emu, c = rig
    c.command('ACB=150000')
    assert c.query_float('MG _ACB') == 149504          # the reference's own example
    assert refused_code(c, 'ACB=1000') == 6
    assert refused_code(c, 'DCB=0') == 6
    assert c.query_float('MG _ACB') == 149504          # a refused value changes nothing


def test_refusals_while_moving_carry_their_tc1_codes(rig):
    emu, c = rig
    assert refused_code(c, 'BGB') == 20                # motor off
    c.command('SHB')
    c.command('SPB=5000')
    c.command('PRB=100000')
    c.command('BGB')
    assert refused_code(c, 'DCB=2048') == 7            # DC only in jog mode while moving
    assert refused_code(c, 'JGB=1000') == 13
    assert refused_code(c, 'BGB') == 21
    assert refused_code(c, 'SHB') == 7
    assert refused_code(c, 'MOB') == 7
    assert refused_code(c, 'PRB=10') == 7
    assert refused_code(c, 'XQ#AUTO') == 1
    c.command('STB')
    wait_for(lambda: c.query_float('MG _BGB') == 0, 20, 'the PR move stopped')
    emu.trip_limit('B', forward=True)
    c.command('JGB=1000')
    assert refused_code(c, 'BGB') == 22


def test_stepper_td_counts_tp_stays_and_ks_delays_the_last_steps(rig):
    emu, c = rig
    c.command('KSB=16')
    c.command('SHB')
    c.command('ACB=1048576')
    c.command('DCB=1048576')
    c.command('SPB=50000')
    c.command('PRB=20000')
    c.command('BGB')
    seen_lag = False
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        td, rp, bg, tp = c.query_floats('MG _TDB,_RPB,_BGB,_TPB', 4)
        if bg == 0 and td != rp:
            seen_lag = True                            # profiler done, steps still coming
        if bg == 0 and td == rp:
            break
    assert seen_lag, '_BG cleared only once TD reached RP: no KS smoothing delay'
    assert td == rp == 20000 and tp == 0               # no encoder: TP does not follow steps
    assert c.query_float('TDB') == 20000 and c.query_float('TPB') == 0


def test_encoder_when_fitted_and_unsolicited_output_marked_by_cw1():
    emu = GalilEmulator(encoders='B', motor_types={'B': 2})
    try:
        c = GalilClient('127.0.0.1', emu.port)         # sends CW1 at connect
        c.command('SHB')
        c.command('PRB=5000')
        c.command('BGB')
        wait_for(lambda: c.query_floats('MG _TDB,_RPB', 2) == [5000, 5000], 20, 'move done')
        assert c.query_float('TPB') == 5000
        raw = socket.create_connection(('127.0.0.1', emu.port), timeout=5)
        wait_for(lambda: emu.clients() == 2, 20, 'the second connection accepted')
        emu.unsolicited('hello')
        data = raw.recv(100)
        assert data == bytes(b | 0x80 for b in b'hello\r\n'), 'CW1: MSB set on unsolicited text'
        assert c.query_float('TDB') == 5000            # the client dropped those bytes
        raw.close()
        c.close()
    finally:
        emu.close()
