"""Workspace-wide pytest setup: an isolated, localhost-only ROS graph per test session."""
import os
import sys
from pathlib import Path

# Before anything imports rclpy: a domain of our own and no traffic beyond this machine.
# Several pytest sessions run at once on this machine: hold an flock on a per-domain lock
# file for the whole session so two sessions never share a domain (pid % 70 alone collides).
def _claim_domain() -> str:
    import fcntl
    start = os.getpid() % 70
    for i in range(70):
        domain = 30 + (start + i) % 70
        fh = open(f'/tmp/flap-ros-domain-{domain}.lock', 'a')
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.close()
            continue
        globals()['_domain_lock'] = fh   # keep it open (and locked) until the session ends
        return str(domain)
    return str(30 + start)


if 'ROS_DOMAIN_ID' not in os.environ:
    os.environ['ROS_DOMAIN_ID'] = _claim_domain()
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('RCUTILS_LOGGING_BUFFERED_STREAM', '0')

sys.path.insert(0, str(Path(__file__).resolve().parent))
