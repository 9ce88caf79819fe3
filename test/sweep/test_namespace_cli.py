"""flap-sweep and flap-monitor resolve their names in the rig's namespace: the standard
``--ros-args -r __ns:=/rig1`` and the ``--namespace /rig1`` shorthand (issue 13 §6)."""
import argparse

import pytest

from flap_common.ros.namespace import add_namespace_option, parse_with_ros_args


def _parser():
    p = argparse.ArgumentParser(prog='flap-x')
    p.add_argument('plan')
    add_namespace_option(p)
    return p


def test_ros_args_are_kept_for_rclpy_and_hidden_from_argparse():
    args, ros = parse_with_ros_args(_parser(), ['p.yaml', '--ros-args', '-r', '__ns:=/rig1'])
    assert args.plan == 'p.yaml' and args.namespace == ''
    assert ros == ['flap-x', 'p.yaml', '--ros-args', '-r', '__ns:=/rig1']


def test_namespace_option_becomes_the_ns_remap():
    args, ros = parse_with_ros_args(_parser(), ['p.yaml', '--namespace', 'rig2/'])
    assert ros[-3:] == ['--ros-args', '-r', '__ns:=/rig2']
    _, ros = parse_with_ros_args(_parser(), ['p.yaml', '--namespace', '/'])
    assert '--ros-args' not in ros, 'the root needs no remap'


def test_a_bad_namespace_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        parse_with_ros_args(_parser(), ['p.yaml', '--namespace', '/2rig'])
    assert exc.value.code == 2 and 'not a valid ROS namespace' in capsys.readouterr().err


@pytest.mark.parametrize('ros_args', [['t', '--ros-args', '-r', '__ns:=/rigx'],
                                      ['t', '--namespace', '/rigx', '--ros-args', '-r', '__ns:=/rigx']])
def test_the_sweep_client_looks_for_the_action_in_its_namespace(ros_args):
    from flap_sweep.ros.sweep_client import run_sweep
    with pytest.raises(TimeoutError, match='/rigx/sweep/run'):
        run_sweep(plan_yaml='name: x\n', ros_args=ros_args, server_timeout_s=0.5, on_feedback=None)


def test_flap_sweep_and_flap_monitor_take_the_namespace_option(capsys):
    from flap_analysis.ros.monitor_cli import main as monitor_main
    from flap_sweep.ros.sweep_client import main as sweep_main
    for main, argv in ((sweep_main, ['p.yaml']), (monitor_main, [])):
        with pytest.raises(SystemExit) as exc:
            main([*argv, '--namespace', '/0bad'])
        assert exc.value.code == 2
    assert capsys.readouterr().err.count('not a valid ROS namespace') == 2
    assert monitor_main(['--once', '--wait', '0.2', '--namespace', '/rigx']) == 0
    assert 'flap-monitor' in capsys.readouterr().out
