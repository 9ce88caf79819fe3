"""Every rig node subscribes through flap_common.ros.inbox (issue 24): a callback that cannot
use a message drops it, counts it and reports it, instead of ending the node."""
import re
from pathlib import Path

SRC = Path(__file__).resolve().parents[2] / 'src'
# client tools a user runs in a terminal, not rig nodes (a bad message ends only the viewer)
EXEMPT = {'inbox.py', 'monitor_node.py', 'demo_session.py', 'sweep_client.py'}


def test_no_rig_node_subscribes_past_the_inbox():
    offenders = []
    for path in sorted(SRC.glob('*/*/ros/*.py')):
        if path.name in EXEMPT:
            continue
        for n, line in enumerate(path.read_text().splitlines(), 1):
            if re.search(r'\bcreate_subscription\(', line):
                offenders.append(f'{path.relative_to(SRC)}:{n}: {line.strip()}')
    assert not offenders, 'subscribe with self.inbox.subscribe(...) instead:\n' + '\n'.join(offenders)
