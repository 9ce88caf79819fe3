import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def pytest_configure(config):
    config.addinivalue_line('markers', 'daq_fix: needs the DAQ that no reader can stall (issue 16, DAQ part)')
    config.addinivalue_line('markers', 'fan_lease: needs the tunnel fan lease (issue 16, tunnel part)')
