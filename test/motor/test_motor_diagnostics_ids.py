"""Diagnostics as diagnostic_updater writes them (issue 25): the motor's hardware_id is the
controller's serial (MG _BN) and address, against the Galil emulator on loopback."""
import pytest

from galil_emulator import GalilEmulator

from flap_motor.backends.galil_client import GalilClient
from flap_motor.device_id import galil_hardware_id


@pytest.fixture
def emu():
    e = GalilEmulator()
    yield e
    e.close()


def test_hardware_id_is_the_controllers_serial_and_address(emu):
    emu.serial_number = 40999
    client = GalilClient('127.0.0.1', emu.port, timeout_s=2.0)
    try:
        assert galil_hardware_id(client) == f'galil-40999@127.0.0.1:{emu.port}'
    finally:
        client.close()


def test_a_controller_that_refuses_bn_is_named_by_its_address(emu, monkeypatch):
    def refuse(op, _orig=emu._mg_operand):
        if op == '_BN':
            from galil_emulator import Refused
            raise Refused(1, 'Unrecognized command')
        return _orig(op)
    monkeypatch.setattr(emu, '_mg_operand', refuse)
    client = GalilClient('127.0.0.1', emu.port, timeout_s=2.0)
    try:
        assert galil_hardware_id(client) == f'galil@127.0.0.1:{emu.port}'
        assert client.query_float('MG _TDB') == pytest.approx(0.0), 'the client still works after'
    finally:
        client.close()
