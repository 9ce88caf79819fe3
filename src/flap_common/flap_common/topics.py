"""Topic and service names of the interface contract (DESIGN.md)."""

FT_WRENCH = '/ft/wrench'
FT_BLOCK = '/ft/wrench_block'
FT_STATUS = '/ft/status'
FT_TARE_OFFSETS = '/ft/tare_offsets'
FT_ANALOG = '/ft/analog'      # flap_msgs/AnalogBlock: trigger / pitot volts on the F/T sample clock
MOTOR_WINGBEAT = '/motor/wingbeat'
MOTOR_STATE = '/motor/state'
MOTOR_HEARTBEAT = '/motor/heartbeat'
MOTOR_SET_WINGBEAT = '/motor/set_wingbeat'
MOTOR_SET_PITCH = '/motor/set_pitch'
MOTOR_STOP = '/motor/stop'
MOTOR_ESTOP = '/motor/estop'
MOTOR_RESET = '/motor/reset'
TUNNEL_STATE = '/tunnel/state'
TUNNEL_SET_WIND = '/tunnel/set_wind_speed'
TUNNEL_CONFIRM = '/tunnel/confirm'
TUNNEL_CONFIRM_WIND_SPEED = '/tunnel/confirm_wind_speed'
TUNNEL_RESET = '/tunnel/reset'
TUNNEL_DYNAMIC_PRESSURE = '/tunnel/dynamic_pressure'
TUNNEL_MEASURED_SPEED = '/tunnel/measured_speed'    # a tunnel program's measured speed (Vector3Stamped, x)
TUNNEL_TEMPERATURE = '/tunnel/temperature'
TUNNEL_STATIC_PRESSURE = '/tunnel/static_pressure'
SWEEP_EVENTS = '/sweep/events'
SWEEP_DRIFT_OFFSETS = '/sweep/drift_offsets'
SWEEP_STATUS = '/sweep/status'
SWEEP_RUN = '/sweep/run'
SWEEP_PAUSE = '/sweep/pause'
SWEEP_RESUME = '/sweep/resume'
SWEEP_CONFIRM_RIG_CHANGE = '/sweep/confirm_rig_change'
RECORDER_TRIALS = '/recorder/trials'   # latched TrialEvent END of each trial a closed bag segment holds whole
RECORDER_DISK = '/recorder/disk'       # latched DiagnosticStatus: the bag's free space; ERROR = disk full
RIG_DESCRIPTION = '/rig/description'
ANALYSIS_TRIAL_RESULT = '/analysis/trial_result'
ANALYSIS_STABILITY = '/analysis/stability'
ANALYSIS_STABILITY_TABLE = '/analysis/stability_table'   # latched: the full table
ANALYSIS_WINDOW_STOP = '/analysis/window_stop'   # flap_msgs/WindowStop: a window's answer is known (issue 27)
DIAGNOSTICS = '/diagnostics'
# the rig model (flap_common.rig_model): URDF, TF and joint states as ROS tools expect them
ROBOT_DESCRIPTION = '/robot_description'    # std_msgs/String, latched
JOINT_STATES = '/joint_states'              # sensor_msgs/JointState: pitch, stroke_left, stroke_right
TF_STATIC = '/tf_static'                    # tf2_msgs/TFMessage, latched
TF = '/tf'

FT_FRAME = 'ft_sensor'

# Names that stay absolute in every namespace: the diagnostics aggregator is global (ROS
# convention), so two rigs share /diagnostics and tell their statuses apart by name.
GLOBAL_NAMES = frozenset({DIAGNOSTICS})


def relative(name: str) -> str:
    """A contract name as nodes use it: relative to the node's namespace ('/ft/wrench' ->
    'ft/wrench'), so it resolves to the contract name at the root and to '/rig1/ft/wrench' in
    /rig1. GLOBAL_NAMES stay absolute."""
    return name if name in GLOBAL_NAMES else name.lstrip('/')


def contract_name(resolved: str, namespace: str) -> str:
    """The contract name of a name resolved in ``namespace`` ('/rig1/ft/wrench', '/rig1' ->
    '/ft/wrench'); a name outside the namespace is returned unchanged."""
    ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
    return resolved[len(ns):] if ns and resolved.startswith(ns + '/') else resolved
