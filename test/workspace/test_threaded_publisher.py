"""flap_common.ros.threaded_publisher over a real ROS graph: everything arrives, in order."""
import pytest

pytest.importorskip('rclpy')

from rosproc import Probe, wait_for  # noqa: E402


def test_every_message_arrives_in_order_and_close_drains():
    from std_msgs.msg import Header
    from flap_common.ros import qos
    from flap_common.ros.threaded_publisher import ThreadedPublisher
    sender, reader = Probe('tp_sender'), Probe('tp_reader')
    try:
        got = reader.collect(Header, '/test/threaded', qos.EVENTS)
        pub = ThreadedPublisher(sender.node, sender.node.create_publisher(Header, '/test/threaded', qos.EVENTS),
                                capacity=1000)
        wait_for(lambda: pub.get_subscription_count() == 1, 30, 'the reader to match')
        for i in range(300):
            pub.publish(Header(frame_id=str(i)))
        assert pub.close(drain_s=30.0) == 0
        wait_for(lambda: len(got) == 300, 30, 'all 300 messages')
        assert [m.frame_id for m in got] == [str(i) for i in range(300)]
        assert pub.dropped == 0 and pub.drainer.delivered == 300 and not pub.drainer.alive
    finally:
        reader.close()
        sender.close()
