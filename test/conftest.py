"""Workspace-wide pytest setup: an isolated, localhost-only ROS graph per test session."""
import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
try:
    from flap_common.domain import claim_domain
except ImportError:  # workspace not sourced: the source tree has it
    sys.path.insert(0, str(HERE.parent / 'src' / 'flap_common'))
    from flap_common.domain import claim_domain

# Before anything imports rclpy: a domain of our own (several pytest sessions may run at once
# on this machine; each holds an flock on its domain) and no traffic beyond this machine.
if 'ROS_DOMAIN_ID' not in os.environ:
    domain = claim_domain(30, 70)
    os.environ['ROS_DOMAIN_ID'] = str(domain if domain is not None else 30 + os.getpid() % 70)
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('RCUTILS_LOGGING_BUFFERED_STREAM', '0')
