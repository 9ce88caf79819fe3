"""analysis_node refuses bad parameters at start with a message naming them."""
from rosproc import NodeProcess


def test_bad_parameters_exit_2_with_the_name():
    for params, name in (({'se_target_per_deg': -1.0}, 'se_target_per_deg'), ({'input': 'udp'}, 'input')):
        node = NodeProcess('flap_analysis', 'analysis_node', params).start()
        code = node.wait(timeout=60)
        node.stop()
        assert code == 2, node.log()
        assert name in node.log()
