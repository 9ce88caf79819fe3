"""One lease holder (issue 24): before, any /motor/heartbeat renewed the lease, so a stranger
or a forgotten second client kept the wings going after the sweep that commanded them died."""
import pytest

from flap_motor.lease_holder import LeaseHolder

S = 1_000_000_000


def test_the_first_heartbeat_takes_the_lease_without_renewing():
    h = LeaseHolder(timeout_ns=2 * S)
    renews, what = h.offer('/sweep_node#a', 0, 0)
    assert not renews and what == 'lease taken by /sweep_node#a'
    assert h.offer('/sweep_node#a', 1, S // 10) == (True, '')


def test_another_identity_is_refused_while_the_holder_beats():
    h = LeaseHolder(timeout_ns=2 * S)
    h.offer('/sweep_node#a', 0, 0)
    for k in range(1, 30):
        assert h.offer('/sweep_node#a', k, k * S // 10)[0]
        renews, why = h.offer('/stranger#b', k, k * S // 10)
        assert not renews and 'held by /sweep_node#a' in why
    assert h.refused == 29 and h.refused_from == {'/stranger#b': 29}


def test_the_lease_is_free_once_the_holder_is_silent_and_a_newcomer_cannot_revive_it():
    h = LeaseHolder(timeout_ns=2 * S)
    h.offer('/sweep_node#a', 0, 0)
    assert h.offer('/sweep_node#a', 1, S)[0]
    assert not h.offer('/stranger#b', 1, 2 * S)[0]          # still held (1 s of silence)
    renews, what = h.offer('/stranger#b', 2, 3 * S + 1)      # 2 s + 1 ns of silence: free
    assert not renews and 'after /sweep_node#a fell silent' in what   # taking it renews nothing
    assert h.offer('/stranger#b', 3, 3 * S + S // 10)[0]
    assert not h.offer('/sweep_node#a', 4, 3 * S + S // 5)[0]


@pytest.mark.parametrize('who, stamp, match', [('', 5, 'without its holder'), ('/sweep_node#a', 3, 'replay')])
def test_no_id_and_stamps_going_backwards_are_refused(who, stamp, match):
    h = LeaseHolder(timeout_ns=2 * S)
    h.offer('/sweep_node#a', 0, 0)
    assert h.offer('/sweep_node#a', 4, 1)[0]
    renews, why = h.offer(who, stamp, 2)
    assert not renews and match in why and h.refused == 1
