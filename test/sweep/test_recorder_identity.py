"""The sweep believes /recorder/trials only from the recorder it identified (issue 24)."""
from flap_sweep.recorder_identity import RecorderIdentity


def test_the_one_expected_writer_is_identified_and_believed():
    r = RecorderIdentity('/recorder_node')
    assert r.check([('/recorder_node', 'aa')]) == (True, 'recorder identified: /recorder_node')
    assert r.check([('/recorder_node', 'aa')]) == (True, '')


def test_a_second_writer_makes_every_confirmation_unbelievable():
    r = RecorderIdentity('/rig1/recorder_node')
    r.check([('/rig1/recorder_node', 'aa')])
    ok, why = r.check([('/rig1/recorder_node', 'aa'), ('/stranger', 'bb')])
    assert not ok and '2 publishers on /recorder/trials (/rig1/recorder_node, /stranger)' in why
    assert r.refused == 1


def test_another_node_alone_is_not_the_recorder():
    r = RecorderIdentity('/recorder_node')
    ok, why = r.check([('/forger', 'cc')])
    assert not ok and 'only /recorder_node confirms' in why
    assert not r.check([])[0]


def test_a_restarted_recorder_is_identified_again():
    r = RecorderIdentity('/recorder_node')
    r.check([('/recorder_node', 'aa')])
    assert r.check([('/recorder_node', 'dd')]) == (True, 'recorder /recorder_node restarted (new writer): identified again')


def test_a_restart_while_the_dead_writer_lingers_is_held_then_believed():
    r = RecorderIdentity('/recorder_node')
    r.check([('/recorder_node', 'aa')])
    both = [('/recorder_node', 'aa'), ('/recorder_node', 'dd')]     # kill -9: 'aa' lingers
    assert not r.check(both)[0] and r.restart_in_progress(both)
    assert r.settle(both) is None
    assert r.settle([('/recorder_node', 'dd')]) is True                # DDS dropped the dead one
    assert r.check([('/recorder_node', 'dd')]) == (True, '')


def test_held_confirmations_are_refused_when_it_was_not_a_restart():
    r = RecorderIdentity('/recorder_node')
    r.check([('/recorder_node', 'aa')])
    both = [('/recorder_node', 'aa'), ('/recorder_node', 'ee')]
    assert r.restart_in_progress(both)
    assert r.settle([('/recorder_node', 'aa')]) is False               # the other writer left
    assert not r.restart_in_progress([('/recorder_node', 'aa'), ('/stranger', 'ee')])
    assert r.settle([('/stranger', 'ee')]) is False
    assert not RecorderIdentity('/recorder_node').restart_in_progress(both)   # none identified yet
