"""Workspace-wide pytest setup: an isolated, localhost-only ROS graph per test session."""
import os
import sys
from pathlib import Path

# Before anything imports rclpy: a domain of our own and no traffic beyond this machine.
os.environ.setdefault('ROS_DOMAIN_ID', str(30 + os.getpid() % 70))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('RCUTILS_LOGGING_BUFFERED_STREAM', '0')

sys.path.insert(0, str(Path(__file__).resolve().parent))
