"""The bag keeps the namespace of the rig it recorded (custom_data flap.namespace), also after a
crash recovery rewrote its metadata.yaml (no ROS)."""
import yaml

from bagtools import TS, read_bag, wrench_cdr, wrench_indices
from flap_bag.segments import SegmentedBag, recover


def custom(path):
    return yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']['custom_data']


def test_namespace_survives_closing_and_recovery(tmp_path):
    t = [1_800_000_000 * 10**9]
    path = tmp_path / 'rig1bag'

    def run(n_first, close):
        bag = SegmentedBag(path, TS, clock_ns=lambda: t[0], flush_period_s=0.1,
                           custom_data={'flap.namespace': '/rig1'})
        bag.register('/ft/wrench', 'geometry_msgs/msg/WrenchStamped')
        bag.open()
        for k in range(n_first, n_first + 500):
            t[0] += 10**6
            bag.write('/ft/wrench', wrench_cdr(k, t[0]))
            bag.tick()
        if close:
            bag.close()
        return bag

    run(0, close=True)
    assert custom(path)['flap.namespace'] == '/rig1'
    run(500, close=False)                     # a recorder killed mid-segment
    assert (path / '.writing').exists()
    assert recover(path, TS), 'the unfinished segment is recovered'
    data = custom(path)
    assert data['flap.namespace'] == '/rig1' and data['flap.recovered'], data
    got = wrench_indices(read_bag(path))
    assert got[:500] == list(range(500)) and len(got) > 500
