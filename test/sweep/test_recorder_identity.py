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
