"""daq_node as a real process over DDS: 9 kHz contiguity, tare, refusals, bad parameters."""
import signal
import time

import numpy as np
import pytest

from rosproc import NodeProcess, Probe, thread_nices, wait_for

from flap_common.ros import qos
from flap_common.wrench_cdr import decode_one


@pytest.fixture(scope='module')
def probe():
    p = Probe('daq_test_probe')
    yield p
    p.close()


def msgs():
    from flap_msgs.msg import DaqStatus, WingState, WrenchBlock
    from geometry_msgs.msg import WrenchStamped
    from std_srvs.srv import Trigger
    return DaqStatus, WingState, WrenchBlock, WrenchStamped, Trigger


def test_streams_9khz_every_sample_contiguous(probe):
    DaqStatus, _, WrenchBlock, WrenchStamped, _ = msgs()
    wrench = probe.collect(WrenchStamped, '/ft/wrench', qos.SENSOR_DATA, raw=True)
    blocks = probe.collect(WrenchBlock, '/ft/wrench_block', qos.SENSOR)
    status = probe.collect(DaqStatus, '/ft/status', qos.STATE)
    with NodeProcess('flap_daq', 'daq_node', {'sample_rate_hz': 9000.0}) as node:
        wait_for(lambda: len(wrench) > 0, 30, 'first /ft/wrench sample')
        start = len(wrench)                           # 4 s of samples, counted not timed
        wait_for(lambda: len(wrench) >= start + 4 * 9000, 120, '36000 more samples')
        n_blocks = len(blocks)
        wait_for(lambda: len(status) >= 2, 10, '/ft/status')
        assert node.alive(), node.log()
        got = list(wrench)
    stamps = np.array([decode_one(r)[0] for r in got], dtype=np.int64)
    d = np.diff(stamps)
    # /ft/wrench is best effort (a viewer stream): a loaded probe may miss samples, never gets one
    # twice or out of order; the stamps are the clock model's mapping (docs/time.md), whose spacing
    # is the period corrected by the fitted rate and a bounded slew (clock.max_slew_ppm 5000), so
    # each step is a whole number of periods within 0.6 %. Every sample is in the blocks (below).
    period = 1e9 / 9000
    k = np.round(d / period)
    assert d.min() >= period * 0.994 and k.min() >= 1, d.min()
    assert np.all(np.abs(d - k * period) <= 0.006 * k * period), np.abs(d - k * period).max()
    assert len(got) >= 4 * 9000
    # blocks: contiguous device indices and stamps consistent with the rate
    bl = blocks[:n_blocks]
    assert len(bl) >= 20
    for a, b in zip(bl, bl[1:]):
        assert b.first_index == a.first_index + len(a.fx)
        ta = a.header.stamp.sec * 10**9 + a.header.stamp.nanosec
        tb = b.header.stamp.sec * 10**9 + b.header.stamp.nanosec
        assert abs((tb - ta) - len(a.fx) * 1e9 / a.sample_rate_hz) <= 1   # the host-time rate
        assert a.device_rate_hz == 9000.0
    # the per-sample stream carries the same values as the blocks
    b = bl[-1]
    tb = b.header.stamp.sec * 10**9 + b.header.stamp.nanosec
    i = int(np.searchsorted(stamps, tb))
    if i < len(stamps) and stamps[i] == tb:
        assert decode_one(got[i])[1][2] == b.fz[0]
    s = status[-1]
    assert s.backend == 'sim' and s.ok and s.samples_dropped == 0 and not s.saturated, s.message
    assert 9000 * 0.5 < s.effective_rate_hz < 9000 * 1.5


def test_tare_zeroes_wind_off_mean_and_is_latched(probe):
    _, _, WrenchBlock, WrenchStamped, Trigger = msgs()
    blocks = probe.collect(WrenchBlock, '/ft/wrench_block', qos.SENSOR)
    with NodeProcess('flap_daq', 'daq_node', {'tare_samples': 2000, 'seed': 5}) as node:
        wait_for(lambda: len(blocks) >= 3, 30, 'wrench blocks')
        before = np.array([[b.fx[0], b.fz[0], b.ty[0]] for b in blocks[-3:]]).mean(axis=0)
        assert abs(before[1]) > 1.0                    # body + wing weight: clearly not zero
        resp = probe.call(Trigger, '/daq_node/tare', Trigger.Request(), timeout=30)
        assert resp.success, resp.message
        assert 'Fz=' in resp.message
        t_resp = time.time_ns()                        # blocks stamped after: tared for sure

        def stamped_after():
            return [b for b in list(blocks)
                    if b.header.stamp.sec * 10**9 + b.header.stamp.nanosec > t_resp]
        wait_for(lambda: len(stamped_after()) >= 8, 20, 'blocks after the tare')
        after = stamped_after()
        fz = np.concatenate([np.asarray(b.fz) for b in after])
        fx = np.concatenate([np.asarray(b.fx) for b in after])
        ty = np.concatenate([np.asarray(b.ty) for b in after])
        assert abs(fz.mean()) < 0.01 and abs(fx.mean()) < 0.01 and abs(ty.mean()) < 5e-4
        # a late joiner gets the offsets that were applied (transient local)
        late = Probe('late_joiner')
        try:
            offs = late.collect(WrenchStamped, '/ft/tare_offsets', qos.LATCHED)
            wait_for(lambda: len(offs) >= 1, 15, 'latched /ft/tare_offsets')
            assert offs[-1].wrench.force.z == pytest.approx(before[1], abs=0.05)
            assert offs[-1].header.frame_id == 'ft_sensor'
        finally:
            late.close()
        assert node.alive(), node.log()


def test_tare_refused_while_flapping(probe):
    _, WingState, WrenchBlock, _, Trigger = msgs()
    pub = probe.node.create_publisher(WingState, '/motor/state', qos.STATE)
    blocks = probe.collect(WrenchBlock, '/ft/wrench_block', qos.SENSOR)
    with NodeProcess('flap_daq', 'daq_node', {'tare_samples': 900}) as node:
        wait_for(lambda: len(blocks) >= 2, 30, 'wrench blocks')

        t_start = probe.node.get_clock().now().nanoseconds

        def flap():
            m = WingState()
            now = probe.node.get_clock().now()
            m.header.stamp = now.to_msg()
            m.phase_rad = float((2 * np.pi * 3.0 * (now.nanoseconds - t_start) / 1e9) % (2 * np.pi))
            m.mode = WingState.RUNNING
            m.frequency_hz = m.frequency_setpoint_hz = 3.0
            m.amplitude_rad = np.pi / 6
            m.kinematics = 'sinusoid'
            pub.publish(m)

        t_flap = time.time_ns()            # (an ordering: blocks stamped after the states began)
        timer = probe.node.create_timer(0.01, flap)

        def flapping_fz():
            """Fz of the last 5 blocks (0.5 s) stamped after the flapping began, if there are 5."""
            after = [b for b in list(blocks) if b.header.stamp.sec * 10**9 + b.header.stamp.nanosec > t_flap]
            return np.concatenate([np.asarray(b.fz) for b in after[-5:]]) if len(after) >= 5 else np.zeros(1)
        try:
            # the sim follows the motor state: 3 Hz flapping -> ~1 N wing inertia on Fz. Once the
            # blocks show it, the DAQ has the RUNNING state (one callback takes it for both)
            wait_for(lambda: flapping_fz().std() > 0.3, 60, 'blocks showing the flapping')
            resp = probe.call(Trigger, '/daq_node/tare', Trigger.Request(), timeout=30)
            assert not resp.success
            assert 'flapping' in resp.message and 'RUNNING' in resp.message
        finally:
            probe.node.destroy_timer(timer)
        assert node.alive(), node.log()


@pytest.mark.parametrize('params, words', [
    ({'sample_rate_hz': -5.0}, 'sample_rate_hz'),
    ({'backend': 'labview'}, 'backend'),
    ({'backend': 'netft', 'netft.rdt_rate_hz': 9000.0}, '7000'),
    ({'backend': 'nidaqmx'}, 'cal_file'),
    ({'sim.body_config': 'wingless'}, 'sim.body_config'),
    ({'cal_file': '/nonexistent.cal'}, 'not found'),
    ({'sim.sensor_rpy_rad': [0.0, 1.0]}, 'sim.sensor_rpy_rad'),
    ({'nidaqmx.terminal_config': 'diff'}, 'nidaqmx.terminal_config'),
])
def test_bad_parameter_refused_at_start(params, words):
    node = NodeProcess('flap_daq', 'daq_node', params).start()
    try:
        code = node.wait(timeout=30)
    finally:
        node.stop()
    assert code == 2, node.log()
    assert words in node.log()


def test_sigterm_exits_cleanly():
    node = NodeProcess('flap_daq', 'daq_node').start()
    wait_for(lambda: 'streaming' in node.log() or not node.alive(), 60, 'daq_node streaming')
    assert node.alive(), node.log()
    assert node.stop(signal.SIGTERM, timeout=15) == 0, node.log()


def test_sim_rig_parameters_at_run_time(probe):
    """The sweep removes the wings / changes the body through parameters of the running node."""
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    _, _, WrenchBlock, _, _ = msgs()
    blocks = probe.collect(WrenchBlock, '/ft/wrench_block', qos.SENSOR)

    def set_param(name, value):
        v = ParameterValue()
        if isinstance(value, bool):
            v.type, v.bool_value = ParameterType.PARAMETER_BOOL, value
        else:
            v.type, v.string_value = ParameterType.PARAMETER_STRING, value
        req = SetParameters.Request(parameters=[Parameter(name=name, value=v)])
        return probe.call(SetParameters, '/daq_node/set_parameters', req, timeout=30).results[0]

    def mean_fz(n_after):
        """Mean Fz of the first n_after blocks stamped after now (the change is in effect)."""
        t0 = time.time_ns()

        def after():
            return [b for b in list(blocks)
                    if b.header.stamp.sec * 10**9 + b.header.stamp.nanosec > t0]
        wait_for(lambda: len(after()) >= n_after, 30, 'blocks')
        return np.concatenate([np.asarray(b.fz) for b in after()[:n_after]]).mean()

    with NodeProcess('flap_daq', 'daq_node') as node:
        wait_for(lambda: len(blocks) >= 2, 30, 'wrench blocks')
        with_wings = mean_fz(5)
        assert set_param('sim.wings_attached', False).successful
        without = mean_fz(5)
        # two 10 g wings weigh 0.196 N (wind off, alpha = 0)
        assert with_wings - without == pytest.approx(-2 * 0.010 * 9.80665, abs=0.02)
        bad = set_param('sim.body_config', 'wingless')
        assert not bad.successful and 'half' in bad.reason
        assert set_param('sim.body_config', 'tail').successful
        assert abs(mean_fz(5) - without) > 0.1           # the tail body is heavier
        assert node.alive(), node.log()


GAMMA_CAL = (__import__('pathlib').Path(__file__).resolve().parents[1] / 'fixtures'
             / 'ati' / 'FT43243-gamma-ip65-SI-65-5.cal')


def test_saturation_flag_diagnostics_and_tare_refusal(probe, tmp_path):
    """A sensor rated 6 N in Fz carrying the ~5.5 N rig weight is above 80 %: saturated."""
    from diagnostic_msgs.msg import DiagnosticArray
    DaqStatus, _, _, _, Trigger = msgs()
    text = GAMMA_CAL.read_text().replace(
        '<UserAxis Name="Fz" values=" 24.79528   0.24874  24.92388   0.17155  24.94441   0.30044 " max="200"/>',
        '<UserAxis Name="Fz" values=" 24.79528   0.24874  24.92388   0.17155  24.94441   0.30044 " max="6"/>')
    assert 'max="6"' in text
    cal = tmp_path / 'small.cal'
    cal.write_text(text)
    status = probe.collect(DaqStatus, '/ft/status', qos.STATE)
    diags = probe.collect(DiagnosticArray, '/diagnostics', qos.STATE)
    with NodeProcess('flap_daq', 'daq_node', {'cal_file': str(cal)}) as node:
        wait_for(lambda: any(s.saturated for s in status), 30, 'saturated /ft/status')
        s = [s for s in status if s.saturated][-1]
        assert s.sensor_serial == 'FT43243'
        assert 0.8 < s.load_fraction[2] < 1.1 and s.load_fraction[0] < 0.1
        wait_for(lambda: any(st.name.startswith('daq_node') and 'saturated' in st.message
                             for d in diags for st in d.status), 15, 'saturation warning')
        st = [st for d in diags for st in d.status if 'saturated' in st.message][-1]
        assert st.level in (DiagnosticStatus_WARN(), b'\x01') and 'Fz' in st.message
        resp = probe.call(Trigger, '/daq_node/tare', Trigger.Request(), timeout=30)
        assert not resp.success and 'saturated' in resp.message
        assert node.alive(), node.log()


def DiagnosticStatus_WARN():
    from diagnostic_msgs.msg import DiagnosticStatus
    return DiagnosticStatus.WARN


def test_netft_backend_node_against_emulator(probe):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rdt_emulator import RdtEmulator, counts_for
    DaqStatus, _, WrenchBlock, _, _ = msgs()
    blocks = probe.collect(WrenchBlock, '/ft/wrench_block', qos.SENSOR)
    status = probe.collect(DaqStatus, '/ft/status', qos.STATE)
    diags = probe.collect(DiagnosticArray, '/diagnostics', qos.STATE)
    # drop rdt_sequence 21000 (index 20999), 3 s into the stream, after discovery has settled;
    # 24000 sent twice; a status word on 25000. Rate and counts come from the box.
    with RdtEmulator(n_records=35000, rate_hz=7000, drop={21000}, duplicate={24000},
                     status={25000: 0x80000001}) as emu:
        params = {'backend': 'netft', 'netft.host': '127.0.0.1', 'netft.port': emu.port,
                  'netft.calinfo_port': emu.calinfo_port, 'netft.http_port': emu.http_port}
        with NodeProcess('flap_daq', 'daq_node', params) as node:
            wait_for(lambda: any(b.first_index > 22000 for b in blocks), 40, 'netft blocks past the drop')
            # >= 1: on a loaded machine the kernel may drop more datagrams on loopback, as on a
            # real network; the count is checked against the published indices below
            wait_for(lambda: any(s.backend == 'netft' and s.samples_dropped >= 1 for s in status),
                     10, 'netft status counting the dropped record '
                     f'{[(s.backend, s.samples_dropped, s.stream_gaps, s.message) for s in status[-3:]]}')
            wait_for(lambda: any(s.sensor_status == 0x80000001 and not s.ok for s in status), 20,
                     'the sensor fault on /ft/status')
            wait_for(lambda: any(st.level == DiagnosticStatus.ERROR and 'status word' in st.message
                                 for d in diags for st in d.status), 15, '/diagnostics ERROR')
            assert node.alive(), node.log()
    s = [s for s in status if s.sensor_status][-1]
    assert s.samples_duplicate == 1 and s.status_errors == 1 and s.sample_rate_hz == 7000.0
    bl = [b for b in blocks if b.device_rate_hz == 7000.0]
    for b in bl:                          # index i carries rdt_sequence i + 1
        assert b.fx[0] == pytest.approx(counts_for(b.first_index + 1)[0] / 1e6)
        assert b.ty[-1] == pytest.approx(counts_for(b.first_index + len(b.ty))[4] / 1e6)
    idx = np.concatenate([b.first_index + np.arange(len(b.fx)) for b in bl])
    assert 20999 not in idx
    assert np.all(np.diff(idx) >= 1)
    # every record lost is counted, and nothing else: a dropped index is never published, and
    # indices the probe did not see (best effort) can only make the gap count larger
    missing = int(idx[-1] + 1 - np.unique(idx).size)
    assert 1 <= s.samples_dropped <= missing, (s.samples_dropped, missing)
    if s.samples_dropped == 1:          # nothing lost on loopback: the drop alone, in place
        assert 20998 in idx and 21000 in idx


def test_sim_sensor_mounting_rotates_the_wrench_into_sensor_axes(probe):
    """sim.sensor_rpy_rad yaw 180 deg: Fz (weight) unchanged, Fx and Ty flip sign."""
    _, _, WrenchBlock, _, _ = msgs()
    blocks = probe.collect(WrenchBlock, '/ft/wrench_block', qos.SENSOR)

    def mean_of(params):
        del blocks[:]
        with NodeProcess('flap_daq', 'daq_node', {'seed': 2, **params}) as node:
            wait_for(lambda: len(blocks) >= 30, 30, 'wrench blocks')
            assert node.alive(), node.log()
        got = blocks[10:30]
        return np.array([[np.mean(b.fx), np.mean(b.fy), np.mean(b.fz), np.mean(b.tx),
                          np.mean(b.ty), np.mean(b.tz)] for b in got]).mean(axis=0)

    aligned = mean_of({})
    yawed = mean_of({'sim.sensor_rpy_rad': [0.0, 0.0, float(np.pi)]})
    assert abs(aligned[2]) > 1.0                             # the rig's weight on Fz
    assert yawed[2] == pytest.approx(aligned[2], abs=0.02)
    assert yawed[4] == pytest.approx(-aligned[4], abs=2e-3)  # Ty flips: R^T about z by pi
    assert yawed[0] == pytest.approx(-aligned[0], abs=0.02)


def test_nidaqmx_without_driver_is_a_clear_start_error():
    import ctypes.util
    if ctypes.util.find_library('nidaqmx'):
        pytest.skip('the NI-DAQmx driver is installed here')
    node = NodeProcess('flap_daq', 'daq_node', {'backend': 'nidaqmx', 'cal_file': str(GAMMA_CAL)}).start()
    try:
        code = node.wait(timeout=30)
    finally:
        node.stop()
    assert code == 2 and 'nidaqmx' in node.log() and 'backend:=sim' in node.log()


def _set_params(probe, values):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    params = []
    for name, value in values.items():
        v = ParameterValue()
        if isinstance(value, float):
            v.type, v.double_value = ParameterType.PARAMETER_DOUBLE, value
        else:
            v.type, v.integer_value = ParameterType.PARAMETER_INTEGER, int(value)
        params.append(Parameter(name=name, value=v))
    res = probe.call(SetParameters, '/daq_node/set_parameters',
                     SetParameters.Request(parameters=params), timeout=30).results
    assert all(r.successful for r in res), [r.reason for r in res]


def test_tare_uses_only_settled_samples_and_never_blocks_the_executor(probe):
    """A 3 s tare: /ft/status and the parameter services keep answering meanwhile; the tare
    averages only samples stamped after the settle stamp; too few of them = refused."""
    from rcl_interfaces.srv import GetParameters
    DaqStatus, _, _, _, Trigger = msgs()
    status = probe.collect(DaqStatus, '/ft/status', qos.STATE)
    with NodeProcess('flap_daq', 'daq_node', {'tare_samples': 27000, 'seed': 3}) as node:
        wait_for(lambda: len(status) >= 2, 30, '/ft/status')
        settle_ns = time.time_ns() + 2_000_000_000          # "the rig settles in 2 s"
        _set_params(probe, {'tare_not_before_ns': settle_ns})
        client = probe.node.create_client(Trigger, '/daq_node/tare')
        assert client.wait_for_service(timeout_sec=30)
        n_status = len(status)
        future = client.call_async(Trigger.Request())
        # while the tare collects (>= 2 s settle + 3 s of samples) the executor serves others
        get = probe.call(GetParameters, '/daq_node/get_parameters',
                         GetParameters.Request(names=['tare_samples']), timeout=30)
        assert get.values[0].integer_value == 27000
        assert not future.done()
        wait_for(lambda: len(status) >= n_status + 2, 30, '/ft/status during the tare')
        assert not future.done()
        wait_for(future.done, 60, 'the tare response')
        resp = future.result()
        assert resp.success, resp.message
        first = int(resp.message.split('from t=')[1].split(' ')[0])
        assert 0 <= first - settle_ns < 112_000          # the first sample at or after it
        # refusal: a settle stamp the node cannot reach in its tare timeout
        _set_params(probe, {'tare_not_before_ns': 0, 'tare_timeout_s': 0.5})
        resp = probe.call(Trigger, '/daq_node/tare', Trigger.Request(), timeout=30)
        assert not resp.success and 'only' in resp.message and 'of 27000' in resp.message
        assert node.alive(), node.log()


def test_low_effective_rate_is_an_error():
    """min_rate_fraction 1.0 with a rate the sim cannot exceed: ok goes false, /diagnostics ERROR."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    DaqStatus, _, _, _, _ = msgs()
    p = Probe('rate_probe')
    try:
        status = p.collect(DaqStatus, '/ft/status', qos.STATE)
        diags = p.collect(DiagnosticArray, '/diagnostics', qos.STATE)
        with NodeProcess('flap_daq', 'daq_node', {'min_rate_fraction': 0.9}) as node:
            wait_for(lambda: any(s.ok for s in status), 60, 'healthy /ft/status')
            # the published rate sits a hair below or above 9000: 1.0 x 9000 trips on any deficit
            _set_params(p, {'min_rate_fraction': 1.0})
            wait_for(lambda: any(not s.ok and 'below' in s.message for s in status), 90,
                     'ok = false on a low rate')
            bad = [s for s in status if not s.ok][-1]
            assert bad.effective_rate_hz < 9000.0 and bad.min_rate_fraction == 1.0
            wait_for(lambda: any(st.level == DiagnosticStatus.ERROR and 'below' in st.message
                                 for d in diags for st in d.status), 15, '/diagnostics ERROR')
            assert node.alive(), node.log()
    finally:
        p.close()


def test_acquisition_runs_at_the_cpu_priority_asked_for_and_says_so():
    """cpu_nice -3: every thread of the node (acquisition, publishers, DDS) at nice -3 once it
    streams, and /diagnostics carries the value; a refusal would be there instead (issue 23)."""
    import os
    import resource
    from diagnostic_msgs.msg import DiagnosticArray
    if os.geteuid() != 0 and resource.getrlimit(resource.RLIMIT_NICE)[0] <= 23:
        pytest.skip('this user may not lower its nice value to -3 (no CAP_SYS_NICE or RLIMIT_NICE)')
    DaqStatus, _, _, _, _ = msgs()
    p = Probe('nice_probe')
    try:
        status = p.collect(DaqStatus, '/ft/status', qos.STATE)
        diags = p.collect(DiagnosticArray, '/diagnostics', qos.STATE)

        def acq_values():
            return [{kv.key: kv.value for kv in st.values} for d in diags for st in d.status
                    if st.name.endswith('F/T acquisition')]
        with NodeProcess('flap_daq', 'daq_node', {'cpu_nice': -3}) as node:
            wait_for(lambda: any(s.ok for s in status), 60, 'healthy /ft/status')
            wait_for(lambda: any('cpu_nice' in v for v in acq_values()), 30, 'cpu_nice on /diagnostics')
            nices = thread_nices(node.proc.pid)
            assert len(nices) >= 4 and set(nices) == {-3}, nices
            assert acq_values()[-1]['cpu_nice'] == '-3' and 'cpu_priority' not in acq_values()[-1]
            assert node.alive(), node.log()
    finally:
        p.close()
