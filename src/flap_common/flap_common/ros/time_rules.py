"""use_sim_time where it cannot apply: the hardware nodes stamp with the device's clock
(docs/time.md: sample stamps from the DAQ's clock model, wingbeat stamps from the controller's
position, the watchdogs and ramps on the steady clock), so a simulated /clock would put stamps
from two timelines into one bag. They refuse it, at start and at run time, with a message that
says where it does apply (flap-analyze, analysis_node, foxglove_node replaying a bag)."""
from __future__ import annotations

from rcl_interfaces.msg import SetParametersResult

from flap_common.ros.params import ParameterError

WHY = ('stamps its data with the device\'s clock (docs/time.md), not with /clock: run it without '
       'use_sim_time; use_sim_time applies to nodes that replay a bag (analysis_node, '
       'foxglove_node with `ros2 bag play --clock`)')


def refuse_sim_time(node) -> None:
    """Raise ParameterError if the node was started with use_sim_time, refuse setting it later."""
    if node.get_parameter('use_sim_time').value:
        raise ParameterError(f'{node.get_name()}: use_sim_time is true, but {node.get_name()} {WHY}')

    def on_set(params) -> SetParametersResult:
        for p in params:
            if p.name == 'use_sim_time' and p.value:
                return SetParametersResult(successful=False,
                                           reason=f'use_sim_time refused: {node.get_name()} {WHY}')
        return SetParametersResult(successful=True)
    node.add_on_set_parameters_callback(on_set)
