"""The ROS side of the rig steps: the request messages the pure step runners
(flap_sweep.rig_steps) send through the sweep node's service clients."""
from __future__ import annotations

from flap_msgs.srv import SetPitch, SetWindSpeed, SetWingbeat
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from std_srvs.srv import Trigger

from flap_sweep.rig_steps import StepConfig, StepError, run_step  # noqa: F401  (the node's imports)


class RosRequests:
    """Builds each service request a step sends (``StepPort.requests``)."""

    @staticmethod
    def set_wind(wind_speed_mps: float) -> SetWindSpeed.Request:
        return SetWindSpeed.Request(wind_speed_mps=float(wind_speed_mps))

    @staticmethod
    def set_pitch(pitch_rad: float) -> SetPitch.Request:
        return SetPitch.Request(pitch_rad=float(pitch_rad))

    @staticmethod
    def set_wingbeat(frequency_hz: float) -> SetWingbeat.Request:
        return SetWingbeat.Request(frequency_hz=float(frequency_hz))

    @staticmethod
    def trigger() -> Trigger.Request:
        return Trigger.Request()

    @staticmethod
    def rig_change(wings_attached: bool, body_config: str) -> SetParameters.Request:
        """The DAQ sim's parameters for wings on/off and the body config (rig_mode sim)."""
        return SetParameters.Request(parameters=[
            Parameter(name='sim.wings_attached', value=ParameterValue(
                type=ParameterType.PARAMETER_BOOL, bool_value=bool(wings_attached))),
            Parameter(name='sim.body_config', value=ParameterValue(
                type=ParameterType.PARAMETER_STRING, string_value=body_config)),
        ])
