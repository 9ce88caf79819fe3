"""The RunSweep goal carries the plan's text, never a path the sweep node opens (issue 24: any
DDS peer could make the sweep host read any file; /dev/zero exhausted its memory), and a bad
plan in a goal is a clear refusal, the node running on."""
import pytest

from rosproc import NodeProcess, Probe, wait_for

pytest.importorskip('flap_msgs.action')
from flap_msgs.action import RunSweep  # noqa: E402


def test_the_goal_has_no_path_field():
    fields = RunSweep.Goal.get_fields_and_field_types()
    assert 'plan_yaml' in fields and 'plan_path' not in fields


def send(probe, client, text):
    fut = client.send_goal_async(RunSweep.Goal(plan_yaml=text))
    wait_for(fut.done, 30, 'the goal answer')
    handle = fut.result()
    assert handle.accepted
    res = handle.get_result_async()
    wait_for(res.done, 60, 'the result')
    return res.result().result


def test_bad_goals_are_refused_and_the_node_runs_on(tmp_path):
    from rclpy.action import ActionClient
    with NodeProcess('flap_sweep', 'sweep_node', {'journal_dir': str(tmp_path)}, log_dir=tmp_path) as node, \
            Probe('goal_probe', events_executor=False) as probe:
        client = ActionClient(probe.node, RunSweep, '/sweep/run')
        wait_for(client.server_is_ready, 60, 'the /sweep/run action server')
        r = send(probe, client, '')
        assert not r.success and 'carries no plan' in r.message
        r = send(probe, client, '/dev/zero')          # text, not a path: never opened
        assert not r.success and 'must be a YAML mapping' in r.message
        r = send(probe, client, 'wind_speeds_mps: [4]\nfrequencies_hz: [2]\nangles_deg: [0]\nn_wingbeats: .inf\n')
        assert not r.success and 'n_wingbeats: must be a finite number' in r.message
        r = send(probe, client, 'wind_speeds_mps: [4]\nfrequencies_hz: [2]\n'
                                'angles_deg: {from: -16, to: 16, step: 1e-9}\n')
        assert not r.success and 'angles_deg.step' in r.message
        assert node.alive(), node.log()
        client.destroy()
