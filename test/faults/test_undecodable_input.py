"""Every node survives an undecodable message on each topic it subscribes to: the message is
dropped, counted per topic and reported on /diagnostics ('<node>: input'), and the node
goes on working (issue 24: one bad /sweep/events message killed the recorder)."""
from __future__ import annotations

import sys
import time
from pathlib import Path

import pytest

from rosproc import NodeProcess, Probe, wait_for

pytest.importorskip('flap_msgs.msg')
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from flap_common.ros import qos  # noqa: E402
from flap_msgs.msg import TrialEvent  # noqa: E402

# no message of any of these types is this short (each starts with a 4-byte CDR header and a
# std_msgs/Header or a string): every decoder must refuse them
GARBAGE = [b'\x00\x01\x00\x00\x07', b'\x00\x01\x00\x00' + b'\xff' * 11,
           b'\x00\x01\x00\x00\x01\x00\x00\x00\x02\x00\x00\x00\xff\xff\xff\x7f']


def _types():
    from diagnostic_msgs.msg import DiagnosticArray as D  # noqa: F401
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import FluidPressure, Temperature
    from std_msgs.msg import Header
    from flap_msgs.msg import (DaqStatus, RigDescription, StabilitySlope, TunnelState, WingState,
                               Wingbeat, WrenchBlock)
    return dict(WrenchStamped=WrenchStamped, FluidPressure=FluidPressure, Temperature=Temperature,
                Header=Header, DaqStatus=DaqStatus, RigDescription=RigDescription,
                StabilitySlope=StabilitySlope, TunnelState=TunnelState, WingState=WingState,
                Wingbeat=Wingbeat, WrenchBlock=WrenchBlock, TrialEvent=TrialEvent)


# node -> (package, params, [(topic, type name, qos)])
NODES = {
    'motor_node': ('flap_motor', {}, [('/motor/heartbeat', 'Header', qos.STATE)]),
    'tunnel_node': ('flap_motor', {}, [('/motor/heartbeat', 'Header', qos.STATE),
                                       ('/tunnel/dynamic_pressure', 'FluidPressure', qos.SENSOR),
                                       ('/tunnel/temperature', 'Temperature', qos.SENSOR)]),
    'daq_node': ('flap_daq', {'sample_rate_hz': 500.0}, [('/motor/state', 'WingState', qos.STATE),
                                                         ('/tunnel/state', 'TunnelState', qos.STATE)]),
    'sweep_node': ('flap_sweep', {}, [('/motor/state', 'WingState', qos.STATE),
                                      ('/ft/status', 'DaqStatus', qos.STATE),
                                      ('/motor/wingbeat', 'Wingbeat', qos.EVENTS),
                                      ('/recorder/trials', 'TrialEvent', qos.LATCHED)]),
    'analysis_node': ('flap_analysis', {}, [('/sweep/events', 'TrialEvent', qos.EVENTS),
                                            ('/motor/wingbeat', 'Wingbeat', qos.EVENTS),
                                            ('/rig/description', 'RigDescription', qos.LATCHED)]),
    # foxglove_node forwards the other topics' CDR as received (the viewer decodes); it decodes
    # the blocks for its preview
    'foxglove_node': ('flap_analysis', {'port': 0}, [('/ft/wrench_block', 'WrenchBlock', qos.blocks(10.0))]),
}


def input_statuses(diags, node):
    return [(st.level, st.message, {kv.key: kv.value for kv in st.values})
            for d in list(diags) for st in d.status if st.name == f'{node}: input']


def dropped_on(status, topic) -> int:
    values = status[2]
    return int(values.get(f'{topic} undecodable', 0)) + int(values.get(f'{topic} rejected', 0))


def _publish_garbage(probe, topic, msg_type, profile):
    pub = probe.node.create_publisher(msg_type, topic, profile)
    wait_for(lambda: pub.get_subscription_count() >= 1, 30, f'the node subscribed to {topic}')
    time.sleep(0.3)
    for g in GARBAGE:
        pub.publish(g)     # bytes: published as serialized, as a foreign or broken peer would


@pytest.mark.parametrize('node', sorted(NODES))
def test_a_node_survives_undecodable_messages_and_reports_them(node, tmp_path):
    package, params, subs = NODES[node]
    types = _types()
    if node == 'sweep_node':
        params = {**params, 'journal_dir': str(tmp_path)}
    proc = NodeProcess(package, node, params, log_dir=tmp_path).start()
    probe = Probe('garbage_probe', events_executor=False)
    try:
        diags = probe.collect(DiagnosticArray, '/diagnostics', qos.STATE)
        for topic, type_name, profile in subs:
            _publish_garbage(probe, topic, types[type_name], profile)
        for topic, _, _ in subs:
            # a latched reader keeps the newest only: at least one of the three arrives
            wait_for(lambda: input_statuses(diags, node) and dropped_on(input_statuses(diags, node)[-1], topic)
                     >= 1 or not proc.alive(), 30, f'{node} reporting the drops on {topic}')
            assert proc.alive(), proc.log()
        level, message, _ = input_statuses(diags, node)[-1]
        assert level == b'\x01' and 'dropped' in message
        assert 'dropped an undecodable message' in proc.log(), proc.log()
        time.sleep(1.0)
        assert proc.alive(), proc.log()
    finally:
        probe.close()
        proc.stop(timeout=20)


def test_the_recorder_drops_undecodable_messages_and_records_on(tmp_path):
    """Before: one short /sweep/events message (or /ft/wrench sample) stopped the recorder; it
    now takes the samples from /ft/wrench_block (issue 23), where a bad block is dropped too."""
    from flap_msgs.msg import Wingbeat, WrenchBlock
    bag = tmp_path / 'bag'
    rec = NodeProcess('flap_sweep', 'recorder_node', {'bag_path': str(bag)}, log_dir=tmp_path).start()
    probe = Probe('garbage_probe', events_executor=False)
    try:
        wait_for(lambda: 'recording ' in rec.log() or not rec.alive(), 60, 'the recorder ready line')
        diags = probe.collect(DiagnosticArray, '/diagnostics', qos.STATE)
        for topic, msg_type, profile in [('/sweep/events', TrialEvent, qos.EVENTS),
                                         ('/ft/wrench_block', WrenchBlock, qos.blocks(10.0)),
                                         ('/motor/wingbeat', Wingbeat, qos.EVENTS)]:
            _publish_garbage(probe, topic, msg_type, profile)
        for topic in ('/sweep/events', '/ft/wrench_block', '/motor/wingbeat'):
            wait_for(lambda: input_statuses(diags, 'recorder_node') and dropped_on(
                input_statuses(diags, 'recorder_node')[-1], topic) == len(GARBAGE) or not rec.alive(),
                30, f'the recorder reporting the drops on {topic}')
            assert rec.alive(), rec.log()
        # a good event after the garbage is recorded as usual
        pub = probe.node.create_publisher(TrialEvent, '/sweep/events', qos.EVENTS)
        wait_for(lambda: pub.get_subscription_count() >= 1, 30, 'the recorder on /sweep/events')
        good = TrialEvent(sweep_id='s', event=TrialEvent.START)
        good.spec.trial_id = 'good'
        pub.publish(good)
        time.sleep(1.0)
        assert rec.alive(), rec.log()
    finally:
        probe.close()
        code = rec.stop(timeout=30)
    assert code == 0, rec.log()
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'recorder'))
    from bagtools import read_bag
    whole = read_bag(bag)
    events = [m for _, m in whole.get('/sweep/events', [])]
    assert [e.spec.trial_id for e in events] == ['good'], 'garbage must not be written, the good event must'
    assert not whole.get('/ft/wrench') and not whole.get('/ft/wrench_block') and not whole.get('/motor/wingbeat')
