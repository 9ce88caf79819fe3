"""daq_node as a managed (lifecycle) node, against the sim and the Net F/T emulator, driven
through the lifecycle services as `ros2 lifecycle set` would: configure reads the box but does
not stream, activate streams, deactivate stops the stream, a failed configure leaves the node
unconfigured with the reason, shutdown from active leaves cleanly."""
from diagnostic_msgs.msg import DiagnosticArray
from flap_common.ros import qos
from flap_daq import rdt
from flap_msgs.msg import WrenchBlock
from std_srvs.srv import Trigger

from lifecycle_client import change_state, get_state, latest_status, configure_fails
from rdt_emulator import RdtEmulator
from rosproc import NodeProcess, Probe, wait_for

DIAG = 'daq_node: F/T acquisition'


def netft_params(emu, **more):
    return {'backend': 'netft', 'netft.host': '127.0.0.1', 'netft.port': emu.port,
            'netft.calinfo_port': emu.calinfo_port, 'netft.http_port': emu.http_port,
            'autostart': False, **more}


def test_netft_configure_reads_the_box_activate_streams_deactivate_stops_it():
    # 3 s per stream: the emulator answers the next request (the stop) once a stream is sent
    with RdtEmulator(n_records=21000, rate_hz=7000) as emu, \
            NodeProcess('flap_daq', 'daq_node', netft_params(emu)) as node, Probe('daq_lc') as probe:
        blocks = probe.collect(WrenchBlock, '/ft/wrench_block', qos.SENSOR)
        diags = probe.collect(DiagnosticArray, '/diagnostics', qos.STATE)
        assert get_state(probe, '/daq_node') == 'unconfigured'
        wait_for(lambda: latest_status(diags, DIAG) is not None, 30, 'diagnostics while unconfigured')
        assert latest_status(diags, DIAG).message.startswith('unconfigured: not connected')
        assert emu.calinfo_requests == 0 and emu.streams_started == 0

        assert change_state(probe, '/daq_node', 'configure')
        assert emu.calinfo_requests >= 1, 'configure reads the calibration counts from the box'
        assert emu.streams_started == 0 and not blocks, 'configured, not streaming'
        resp = probe.call(Trigger, '/daq_node/tare', Trigger.Request())
        assert not resp.success and 'inactive' in resp.message

        assert change_state(probe, '/daq_node', 'activate')
        wait_for(lambda: len(blocks) >= 5, 60, 'wrench blocks once active')
        assert emu.streams_started == 1

        assert change_state(probe, '/daq_node', 'deactivate')
        wait_for(lambda: emu.requests[-1][1] == rdt.CMD_STOP, 30, 'the RDT stop request (deactivate)')
        n = len(blocks)
        seen = len(diags)
        wait_for(lambda: sum(1 for d in diags[seen:] for st in d.status if st.name == DIAG
                             and st.message.startswith('inactive: not streaming')) >= 2, 30,
                 'two diagnostics periods reporting inactive')
        assert len(blocks) == n, 'no wrench block after deactivate'

        assert change_state(probe, '/daq_node', 'activate')
        wait_for(lambda: len(blocks) >= n + 5, 60, 'streaming again after a second activate')
        assert emu.streams_started == 2
        assert change_state(probe, '/daq_node', 'shutdown')
        assert node.wait(60) == 0
        wait_for(lambda: emu.requests[-1][1] == rdt.CMD_STOP, 30, 'the RDT stop request (shutdown)')


def test_netft_unreachable_box_fails_configure_and_stays_unconfigured():
    with RdtEmulator(n_records=10) as emu:
        params = netft_params(emu)
    # the emulator is closed: nothing answers on its ports now
    with NodeProcess('flap_daq', 'daq_node', params) as node, Probe('daq_lc_bad') as probe:
        diags = probe.collect(DiagnosticArray, '/diagnostics', qos.STATE)
        st = configure_fails(probe, node, '/daq_node', diags, DIAG)
        assert 'backend netft failed to start' in st.message


def test_sim_streams_only_while_active():
    with NodeProcess('flap_daq', 'daq_node', {'autostart': False}) as node, Probe('daq_lc_sim') as probe:
        blocks = probe.collect(WrenchBlock, '/ft/wrench_block', qos.SENSOR)
        assert change_state(probe, '/daq_node', 'configure')
        assert get_state(probe, '/daq_node') == 'inactive' and not blocks
        assert change_state(probe, '/daq_node', 'activate')
        wait_for(lambda: len(blocks) >= 3, 60, 'sim blocks once active')
        assert change_state(probe, '/daq_node', 'deactivate')
        assert change_state(probe, '/daq_node', 'cleanup')
        assert get_state(probe, '/daq_node') == 'unconfigured'
        assert node.alive()
