"""foxglove_node under the sim graph, seen through a Foxglove WebSocket client.

The client reads the advertised channels, checks each ros2msg schema against our .msg files,
subscribes, and decodes what arrives with rosbags' CDR decoder, its types parsed from the
advertised schemas (independent of our code): values equal what the graph published.
"""
import bisect
import re
import socket

import numpy as np
import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from rosproc import NodeProcess, Probe, wait_for
from test_core import check_schema_against_msg_files
from wsclient import FoxgloveTestClient

from flap_common.ros import qos

PORT_RE = re.compile(r'serving \d+ channels on ws://[^:]+:(\d+)')
EXPECTED = {
    '/ft/wrench_preview': 'geometry_msgs/msg/WrenchStamped',
    '/ft/wrench_block': 'flap_msgs/msg/WrenchBlock',
    '/ft/status': 'flap_msgs/msg/DaqStatus',
    '/ft/tare_offsets': 'geometry_msgs/msg/WrenchStamped',
    '/motor/state': 'flap_msgs/msg/WingState',
    '/motor/wingbeat': 'flap_msgs/msg/Wingbeat',
    '/tunnel/state': 'flap_msgs/msg/TunnelState',
    '/sweep/events': 'flap_msgs/msg/TrialEvent',
    '/sweep/status': 'flap_msgs/msg/SweepStatus',
    '/rig/description': 'flap_msgs/msg/RigDescription',
    '/analysis/trial_result': 'flap_msgs/msg/TrialResult',
    '/analysis/stability': 'flap_msgs/msg/StabilitySlope',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
}


def url_of(node: NodeProcess, timeout: float = 60.0) -> str:
    wait_for(lambda: PORT_RE.search(node.log()) or not node.alive(), timeout, 'foxglove_node serving')
    assert node.alive(), node.log()
    return f'ws://127.0.0.1:{PORT_RE.search(node.log()).group(1)}'


def store_from_schemas(channels: dict) -> object:
    """A rosbags typestore whose types come only from the advertised schema texts."""
    store = get_typestore(Stores.EMPTY)
    types = {}
    for ch in channels.values():
        types.update(get_types_from_msg(ch['schema'], ch['schemaName']))
    store.register(types)
    return store


@pytest.fixture(scope='module')
def graph():
    from flap_msgs.msg import RigDescription, WingState, WrenchBlock
    probe = Probe('foxglove_test_feed')
    blocks = probe.collect(WrenchBlock, '/ft/wrench_block', qos.SENSOR, raw=True)
    states = probe.collect(WingState, '/motor/state', qos.STATE, raw=True)
    rig = RigDescription(chord_m=0.1234, span_m=0.2468, tip_radius_m=0.3131, amplitude_rad=0.5236,
                         wing_area_m2=0.0617, le_offset_m=0.0631, sensor_serial='FT-FOXGLOVE-42')
    pub_rig = probe.node.create_publisher(RigDescription, '/rig/description', qos.LATCHED)
    pub_rig.publish(rig)     # before the node starts: it must get it through transient local
    procs = [NodeProcess('flap_daq', 'daq_node', {'backend': 'sim'}),
             NodeProcess('flap_motor', 'motor_node', {'backend': 'sim'}),
             NodeProcess('flap_analysis', 'foxglove_node', {'port': 0})]
    try:
        for p in procs:
            p.start()
        yield dict(probe=probe, blocks=blocks, states=states, rig=rig, fox=procs[-1],
                   url=url_of(procs[-1]))
    finally:
        for p in reversed(procs):
            p.stop()
        probe.close()


def test_channels_schemas_values_preview_rate_and_late_client(graph):
    from flap_msgs.msg import SweepStatus, TrialResult
    with FoxgloveTestClient(graph['url']) as client:
        client.wait(lambda: set(EXPECTED) <= set(client.channels), 60, 'every channel advertised')
        assert '/ft/wrench' not in client.channels          # full rate is opt-in
        for topic, msgtype in EXPECTED.items():
            ch = client.channels[topic]
            assert (ch['encoding'], ch['schemaEncoding'], ch['schemaName']) == ('cdr', 'ros2msg', msgtype)
            check_schema_against_msg_files(msgtype, ch['schema'])
        store = store_from_schemas(client.channels)
        client.subscribe(EXPECTED)
        # latched, published before the node started: arrives on subscribe
        client.wait(lambda: client.messages.get('/rig/description'), 30, '/rig/description')
        got_rig = store.deserialize_cdr(client.messages['/rig/description'][0][1], EXPECTED['/rig/description'])
        rig = graph['rig']
        assert got_rig.sensor_serial == rig.sensor_serial and got_rig.chord_m == rig.chord_m
        assert (got_rig.span_m, got_rig.le_offset_m) == (rig.span_m, rig.le_offset_m)

        def stamp_ns(payload, msgtype):
            h = store.deserialize_cdr(bytes(payload), msgtype).header.stamp
            return h.sec * 10**9 + h.nanosec

        def previews_the_probe_saw() -> int:
            """Previews stamped after the probe's first block: the probe may match the DAQ later
            than the node does (discovery under load), and the values are checked against it."""
            prev = client.messages.get('/ft/wrench_preview', [])
            if not graph['blocks'] or not prev:
                return 0
            t0 = stamp_ns(graph['blocks'][0], EXPECTED['/ft/wrench_block'])
            k = bisect.bisect_left(range(len(prev)), t0,
                                   key=lambda i: stamp_ns(prev[i][1], EXPECTED['/ft/wrench_preview']))
            return len(prev) - k
        client.wait(lambda: previews_the_probe_saw() > 500 * 4, 90, '4 s of preview the probe saw samples of')
        # events published while the client is subscribed
        pub_trial = graph['probe'].node.create_publisher(TrialResult, '/analysis/trial_result', qos.EVENTS)
        pub_status = graph['probe'].node.create_publisher(SweepStatus, '/sweep/status', qos.LATCHED)
        trial = TrialResult(sweep_id='fox-sweep', strouhal=0.2345, cm_le=-0.0321, cl=0.5, valid=True,
                            n_wingbeats_used=17, message='ok')
        trial.spec.trial_id = 't-fox'
        trial.spec.pitch_rad = 0.0698
        client.wait(lambda: graph['probe'].node.count_subscribers('/analysis/trial_result') > 0, 30,
                    'foxglove_node subscribed to /analysis/trial_result')
        pub_trial.publish(trial)
        pub_status.publish(SweepStatus(sweep_id='fox-sweep', state='RECORD', n_trials=9, trial_index=3))
        client.wait(lambda: client.messages.get('/analysis/trial_result') and client.messages.get('/sweep/status'),
                    30, 'the published TrialResult and SweepStatus')
        client.pump(0.5)
        msgs = {t: list(v) for t, v in client.messages.items()}

    tr = store.deserialize_cdr(msgs['/analysis/trial_result'][-1][1], EXPECTED['/analysis/trial_result'])
    assert (tr.sweep_id, tr.spec.trial_id, tr.strouhal, tr.cm_le, tr.spec.pitch_rad, tr.n_wingbeats_used) == \
        ('fox-sweep', 't-fox', 0.2345, -0.0321, 0.0698, 17)
    st = store.deserialize_cdr(msgs['/sweep/status'][-1][1], EXPECTED['/sweep/status'])
    assert (st.state, st.n_trials, st.trial_index) == ('RECORD', 9, 3)

    # raw forwarding: the blocks and wing states are byte for byte what the graph published
    # (compared where both saw a message: the probe and the node join the daq at different times)
    first = lambda p: store.deserialize_cdr(p, EXPECTED['/ft/wrench_block']).first_index  # noqa: E731
    ws_blocks = {first(p): p for _, p in msgs['/ft/wrench_block']}

    def common():
        """(probe blocks by first index, indices both saw, samples in those blocks)"""
        probe_blocks = {first(bytes(b)): bytes(b) for b in list(graph['blocks'])}
        both = sorted(set(probe_blocks) & set(ws_blocks))
        n = sum(len(store.deserialize_cdr(probe_blocks[i], EXPECTED['/ft/wrench_block']).fz) for i in both)
        return probe_blocks, both, n
    # the probe may lag the node: wait until it has the blocks the client got (the client's are
    # fixed); a loaded sim DAQ sends larger blocks, not fewer samples: count samples, not blocks
    wait_for(lambda: common()[2] >= 9000, 60,
             f'9000 samples seen by both the probe and the websocket client {common()[1:]}')
    probe_blocks, both, n_common = common()
    assert all(ws_blocks[i] == probe_blocks[i] for i in both)
    def stamp(p):
        h = store.deserialize_cdr(p, EXPECTED['/motor/state']).header.stamp
        return h.sec * 10**9 + h.nanosec
    probe_states = {stamp(bytes(m)): bytes(m) for m in list(graph['states'])}
    ws_by_stamp = {stamp(p): p for _, p in msgs['/motor/state']}
    both = sorted(set(probe_states) & set(ws_by_stamp))     # (STATE keeps 10: either may drop)
    assert len(both) >= 20, (len(probe_states), len(ws_by_stamp), len(both))
    assert all(ws_by_stamp[t] == probe_states[t] for t in both)
    ws_states = [ws_by_stamp[t] for t in both]
    from flap_msgs.msg import WingState
    from rclpy.serialization import deserialize_message
    for p in ws_states[::10]:            # rosbags (types from the schema) reads what rclpy reads
        a, b = store.deserialize_cdr(p, EXPECTED['/motor/state']), deserialize_message(p, WingState)
        assert (a.theta_rad, a.phase_rad, a.amplitude_rad, a.kinematics, a.mode, a.wingbeat_index) == \
            (b.theta_rad, b.phase_rad, b.amplitude_rad, b.kinematics, b.mode, b.wingbeat_index)

    # the preview: 18-sample means (500 Hz of 9 kHz) of the published samples
    idx, t, fz, ty = [], [], [], []
    t_ref = None                   # times relative to the first block's stamp (float64 ns precision)
    for raw in graph['blocks']:
        b = store.deserialize_cdr(bytes(raw), EXPECTED['/ft/wrench_block'])
        n = len(b.fz)
        idx.append(b.first_index + np.arange(n))
        t0 = b.header.stamp.sec * 10**9 + b.header.stamp.nanosec
        t_ref = t0 if t_ref is None else t_ref
        t.append((t0 - t_ref) + np.arange(n) * 1e9 / b.sample_rate_hz)
        fz.append(b.fz), ty.append(b.ty)
        # the device's rate, and the rate on the host timeline (the clock model's, issue 21)
        assert b.device_rate_hz == 9000.0 and abs(b.sample_rate_hz / 9000.0 - 1) < 0.006
    idx, t, fz, ty = map(np.concatenate, (idx, t, fz, ty))
    assert np.all(np.diff(idx) == 1)
    whole = (idx[0] + (-idx[0]) % 18, idx[-1] - (idx[-1] + 1) % 18)   # complete bins only
    sel = (idx >= whole[0]) & (idx <= whole[1])
    exp_fz = fz[sel].reshape(-1, 18).mean(axis=1)
    exp_ty = ty[sel].reshape(-1, 18).mean(axis=1)
    exp_t = t[sel].reshape(-1, 18).mean(axis=1)
    prev = [store.deserialize_cdr(p, EXPECTED['/ft/wrench_preview']) for _, p in msgs['/ft/wrench_preview']]
    pt = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec - t_ref for m in prev], dtype=np.int64)
    k = np.searchsorted(exp_t, pt - 2)
    ok = (k < len(exp_t)) & (np.abs(exp_t[np.minimum(k, len(exp_t) - 1)] - pt) <= 2)
    inside = (pt >= exp_t[0] - 2) & (pt <= exp_t[-1] + 2)     # preview points the probe saw samples of
    assert inside.sum() > 500 * 3 and np.all(ok[inside]), \
        f'{ok[inside].sum()} of {inside.sum()} preview stamps are 18-sample mean times'
    kk = k[ok]
    np.testing.assert_allclose([m.wrench.force.z for m, o in zip(prev, ok) if o], exp_fz[kk], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose([m.wrench.torque.y for m, o in zip(prev, ok) if o], exp_ty[kk], rtol=1e-12, atol=1e-12)
    assert all(m.header.frame_id == 'ft_sensor' for m in prev)
    # rate over the span of sample stamps (not wall clock)
    span_s = (pt.max() - pt.min()) / 1e9
    assert span_s > 3.0
    assert (len(np.unique(pt)) - 1) / span_s == pytest.approx(500.0, rel=0.05)

    # a client that connects late still gets the rig description (and the last sweep status)
    with FoxgloveTestClient(graph['url']) as late:
        late.wait(lambda: '/rig/description' in late.channels and '/sweep/status' in late.channels, 30,
                  'advertise')
        late.subscribe(['/rig/description', '/sweep/status'])
        late.wait(lambda: late.messages.get('/rig/description') and late.messages.get('/sweep/status'),
                  30, 'the latched messages on subscribe')
        r = store.deserialize_cdr(late.messages['/rig/description'][0][1], EXPECTED['/rig/description'])
        assert r.sensor_serial == 'FT-FOXGLOVE-42'
        s = store.deserialize_cdr(late.messages['/sweep/status'][0][1], EXPECTED['/sweep/status'])
        assert s.state == 'RECORD'
    assert graph['fox'].alive(), graph['fox'].log()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def test_port_taken_is_a_clear_error():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        s.listen()
        port = s.getsockname()[1]
        node = NodeProcess('flap_analysis', 'foxglove_node', {'port': port}).start()
        try:
            rc = node.wait(timeout=60)
        finally:
            node.stop()
    assert rc == 2, node.log()
    assert f'127.0.0.1:{port} is already in use' in node.log() and 'port:=' in node.log()


def test_open_address_warns_and_full_rate_is_opt_in():
    port = free_port()
    with NodeProcess('flap_analysis', 'foxglove_node',
                     {'address': '0.0.0.0', 'port': port, 'full_rate_wrench': True}) as node:
        url = url_of(node)
        assert url.endswith(f':{port}')
        assert re.search(r'WARN.*open to the network', node.log()), node.log()
        with FoxgloveTestClient(url) as client:
            client.wait(lambda: '/ft/wrench' in client.channels and '/ft/wrench_preview' in client.channels,
                        30, '/ft/wrench advertised')
            assert client.channels['/ft/wrench']['schemaName'] == 'geometry_msgs/msg/WrenchStamped'
        # a change that cannot take effect on the running server is refused
        from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
        from rcl_interfaces.srv import SetParameters
        with Probe('foxglove_param_probe') as probe:
            req = SetParameters.Request(parameters=[Parameter(name='port', value=ParameterValue(
                type=ParameterType.PARAMETER_INTEGER, integer_value=port + 1))])
            res = probe.call(SetParameters, '/foxglove_node/set_parameters', req, timeout=30)
            assert not res.results[0].successful and 'read-only' in res.results[0].reason.lower()
