"""flap-demo's Foxglove node: 8765 when free, another free port when it is taken."""
import socket

from flap_sweep.cli import demo


def test_preferred_port_when_free_else_another_free_one(tmp_path):
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        s.listen()
        taken = s.getsockname()[1]
        other = demo.foxglove_port(taken)
        assert other != taken
        with socket.socket() as probe:
            probe.bind(('127.0.0.1', other))           # really free
    assert demo.foxglove_port(taken) == taken           # released again: preferred
    specs = {s.name: s for s in demo.graph(tmp_path, {'foxglove': {'port': str(other)}})}
    fox = specs['foxglove']
    assert fox.argv[0].endswith('foxglove_node') and f'port:={other}' in fox.argv
    assert fox.stop_group == specs['analysis'].stop_group      # stopped before the recorder
