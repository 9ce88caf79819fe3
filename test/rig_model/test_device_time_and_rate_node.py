"""Hardware nodes refuse use_sim_time (device time rules) with a clear message, and daq_node
reports '/ft/wrench topic status' as diagnostic_updater's FrequencyStatus would (issue 25)."""
import pytest

from rosproc import NodeProcess, Probe, wait_for


@pytest.mark.parametrize('package,node', [('flap_daq', 'daq_node'), ('flap_motor', 'motor_node'),
                                          ('flap_motor', 'tunnel_node')])
def test_hardware_nodes_refuse_sim_time(tmp_path, package, node):
    proc = NodeProcess(package, node, {'use_sim_time': True}, log_dir=tmp_path).start()
    try:
        assert proc.wait(timeout=60) == 2, proc.log()
    finally:
        proc.stop()
    log = proc.log()
    assert 'use_sim_time is true' in log and "device's clock" in log, log


def test_daq_node_reports_the_wrench_rate_against_the_sample_rate(tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from flap_common.ros import qos
    with Probe('rate_probe') as probe, \
            NodeProcess('flap_daq', 'daq_node', {'backend': 'sim', 'sample_rate_hz': 1000.0},
                        log_dir=tmp_path):
        diags = probe.collect(DiagnosticArray, '/diagnostics', qos.STATE)

        def rate_status():
            return [s for d in diags for s in d.status if s.name == 'daq_node: /ft/wrench topic status']
        wait_for(lambda: len(rate_status()) >= 3, 60, 'three /ft/wrench rate statuses')
        st = rate_status()[-1]
        values = {kv.key: kv.value for kv in st.values}
        assert float(values['Target frequency (Hz)']) == 1000.0
        assert float(values['Minimum acceptable frequency (Hz)']) == pytest.approx(900.0)
        assert float(values['Maximum acceptable frequency (Hz)']) == pytest.approx(1100.0)
        assert int(values['Events since startup']) > 0
        assert st.message in ('Desired frequency met', 'Frequency too low.', 'Frequency too high.')
        assert st.hardware_id, 'the sensor serial or backend names the device'
