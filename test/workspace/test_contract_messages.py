"""flap_msgs matches the DESIGN.md contract and every contract message survives DDS between processes."""
import subprocess
import sys
from pathlib import Path

import pytest

from contract import CONSTANTS, CONTRACT
from fill import filled
from rosproc import Probe, wait_for

flap_msgs = pytest.importorskip('flap_msgs.msg', reason='flap_msgs not built: run make setup')

HERE = Path(__file__).resolve().parent


@pytest.mark.parametrize('name', sorted(CONTRACT))
def test_contract_fields_present_with_their_types(name):
    fields = getattr(flap_msgs, name).get_fields_and_field_types()
    for field, typ in CONTRACT[name]:
        assert field in fields, f'{name} lacks contract field {field}'
        assert fields[field] == typ, f'{name}.{field} is {fields[field]}, the contract says {typ}'


def test_trial_event_constants():
    for const, value in CONSTANTS['TrialEvent'].items():
        assert getattr(flap_msgs.TrialEvent, const) == value


def test_every_contract_message_round_trips_between_processes():
    from flap_common.ros.qos import LATCHED
    names = sorted(CONTRACT)
    proc = subprocess.Popen([sys.executable, str(HERE / 'roundtrip_publisher.py'), *names],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        with Probe('roundtrip_probe') as probe:
            got = {n: probe.collect(getattr(flap_msgs, n), f'/roundtrip/{n}', LATCHED) for n in names}
            wait_for(lambda: all(got.values()), 30, 'one message of every contract type')
            for n in names:
                assert got[n][0] == filled(getattr(flap_msgs, n)), f'{n} changed in transit'
    finally:
        proc.terminate()
        out, _ = proc.communicate(timeout=10)
    assert proc.returncode in (0, -15), out
