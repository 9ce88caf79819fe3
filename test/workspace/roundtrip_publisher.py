"""Publisher process for the contract round-trip test: one filled message per contract type.

Run as a separate process; publishes each message latched on /roundtrip/<Type> and spins until
SIGINT/SIGTERM.
"""
import signal
import sys

import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

sys.path.insert(0, __file__.rsplit('/', 1)[0])
from fill import filled  # noqa: E402

import flap_msgs.msg  # noqa: E402

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def main() -> None:
    rclpy.init()
    node = rclpy.create_node('roundtrip_publisher')
    pubs = []
    for name in sys.argv[1:]:
        cls = getattr(flap_msgs.msg, name)
        pub = node.create_publisher(cls, f'/roundtrip/{name}', LATCHED)
        pub.publish(filled(cls))
        pubs.append(pub)
    print('published', flush=True)
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    try:
        while not stop:
            rclpy.spin_once(node, timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    node.destroy_node()
    rclpy.shutdown()


if __name__ == '__main__':
    main()
