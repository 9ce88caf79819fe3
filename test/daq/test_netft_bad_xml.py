"""A malformed netftapi2.xml is a clear BackendFault naming the page, not an XML ParseError
past the device-fault handlers (issue 24)."""
import pytest

from flap_daq import rdt
from flap_daq.backend import BackendFault
from flap_daq.backends.netft import NetFTBackend
from rdt_emulator import RdtEmulator


@pytest.mark.parametrize('page', ['<netft><comrdtrate>1000</netft', 'not xml at all', '',
                                  '<?xml version="1.0"?><netft><comrdtrate>fast</comrdtrate></netft>'])
def test_a_malformed_netftapi2_is_a_backend_fault(page):
    with RdtEmulator(n_records=10, rate_hz=1000) as emu:
        emu.netftapi2 = lambda: page
        be = NetFTBackend('127.0.0.1', emu.port, calinfo_port=emu.calinfo_port, http_port=emu.http_port)
        with pytest.raises(BackendFault, match='netftapi2.xml') as err:
            be.start()
        be.stop()
    assert 'give netft.rdt_rate_hz' in str(err.value)


def test_parse_netftapi2_names_bad_xml():
    with pytest.raises(ValueError, match='not valid XML'):
        rdt.parse_netftapi2('<netft><cfgcpf>1')
