"""What the recorder checks before writing (issue 24): a garbled message is refused, a good
one of any frame_id passes, the contract typestore decides for the other topics."""
import numpy as np
import pytest

from flap_bag.typestore import flap_typestore
from flap_common.wrench_cdr import CdrError, encode_wrench_stamped
from flap_sweep.recorder_input import checker

REC = encode_wrench_stamped(np.array([123456789], np.int64), np.ones((1, 6)))[0]


@pytest.mark.parametrize('bad', [b'', b'\x00\x01\x00\x00\x07', REC[:20], REC[:-1],
                                 REC[:12] + b'\xff\xff\xff\x7f' + REC[16:], b'\x07' + REC[1:]])
def test_a_garbled_sample_is_refused_even_after_good_ones(bad):
    check = checker(None, '/ft/wrench', 'geometry_msgs/msg/WrenchStamped')
    check(REC)
    with pytest.raises(CdrError):
        check(bad)
    check(REC)
    check(encode_wrench_stamped(np.array([1], np.int64), np.ones((1, 6)), frame_id='another_frame')[0])


def test_other_topics_are_decoded_with_the_typestore():
    ts = flap_typestore()
    check = checker(ts, '/motor/wingbeat', 'flap_msgs/msg/Wingbeat')
    msg = ts.types['flap_msgs/msg/Wingbeat'](header=ts.types['std_msgs/msg/Header'](
        stamp=ts.types['builtin_interfaces/msg/Time'](sec=1, nanosec=2), frame_id=''), index=3, period_s=0.25)
    check(ts.serialize_cdr(msg, 'flap_msgs/msg/Wingbeat'))
    with pytest.raises(CdrError, match='not a flap_msgs/msg/Wingbeat'):
        check(b'\x00\x01\x00\x00\x07')
