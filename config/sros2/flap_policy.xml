<?xml version="1.0" encoding="UTF-8"?>
<!-- SROS2 permissions of the flap graph (docs/network-security.md): one enclave per node; each
     may publish, subscribe, serve and call only what is listed. Names are relative (no leading
     slash), as SROS2 expects; ~/ is the node's own name. Checked by
     test/workspace/test_sros2_policy.py against flap_common.topics and the nodes' sources.
     Needs a full ROS 2 install: the PyPI Fast DDS is built without security. -->
<policy version="0.2.0">
  <enclaves>
    <!-- F/T acquisition -->
    <enclave path="/flap/daq_node">
      <profiles>
        <profile ns="/" node="daq_node">
          <topics publish="ALLOW">
            <topic>rosout</topic>
            <topic>parameter_events</topic>
            <topic>ft/wrench</topic>
            <topic>ft/wrench_block</topic>
            <topic>ft/status</topic>
            <topic>ft/tare_offsets</topic>
            <topic>diagnostics</topic>
            <topic>ft/analog</topic>
            <topic>tunnel/dynamic_pressure</topic>
            <topic>~/transition_event</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>parameter_events</topic>
            <topic>motor/state</topic>
            <topic>tunnel/state</topic>
            <topic>sweep/events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/tare</service>
            <service>~/change_state</service>
            <service>~/get_state</service>
            <service>~/get_available_states</service>
            <service>~/get_available_transitions</service>
            <service>~/get_transition_graph</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <!-- wingbeat motor and pitch arm -->
    <enclave path="/flap/motor_node">
      <profiles>
        <profile ns="/" node="motor_node">
          <topics publish="ALLOW">
            <topic>rosout</topic>
            <topic>parameter_events</topic>
            <topic>motor/state</topic>
            <topic>motor/wingbeat</topic>
            <topic>diagnostics</topic>
            <!-- the rig model (flap_common.ros.rig_model): URDF, measured joints, frames -->
            <topic>robot_description</topic>
            <topic>joint_states</topic>
            <topic>tf_static</topic>
            <topic>tf</topic>
            <topic>~/transition_event</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>parameter_events</topic>
            <topic>motor/heartbeat</topic>
            <topic>sweep/events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>motor/set_wingbeat</service>
            <service>motor/set_pitch</service>
            <service>motor/stop</service>
            <service>motor/estop</service>
            <service>motor/reset</service>
            <service>motor/confirm_pitch</service>
            <service>~/change_state</service>
            <service>~/get_state</service>
            <service>~/get_available_states</service>
            <service>~/get_available_transitions</service>
            <service>~/get_transition_graph</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <!-- tunnel fan -->
    <enclave path="/flap/tunnel_node">
      <profiles>
        <profile ns="/" node="tunnel_node">
          <topics publish="ALLOW">
            <topic>rosout</topic>
            <topic>parameter_events</topic>
            <topic>tunnel/state</topic>
            <topic>diagnostics</topic>
            <topic>tunnel/measured_speed</topic>
            <topic>~/transition_event</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>parameter_events</topic>
            <topic>motor/heartbeat</topic>
            <topic>tunnel/dynamic_pressure</topic>
            <topic>tunnel/static_pressure</topic>
            <topic>tunnel/temperature</topic>
            <topic>tunnel/measured_speed</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>tunnel/set_wind_speed</service>
            <service>tunnel/confirm</service>
            <service>tunnel/confirm_wind_speed</service>
            <service>tunnel/reset</service>
            <service>~/change_state</service>
            <service>~/get_state</service>
            <service>~/get_available_states</service>
            <service>~/get_available_transitions</service>
            <service>~/get_transition_graph</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <!-- the only node that commands the rig and holds the actuators' lease -->
    <enclave path="/flap/sweep_node">
      <profiles>
        <profile ns="/" node="sweep_node">
          <topics publish="ALLOW">
            <topic>rosout</topic>
            <topic>parameter_events</topic>
            <topic>sweep/events</topic>
            <topic>sweep/status</topic>
            <topic>rig/description</topic>
            <topic>sweep/drift_offsets</topic>
            <topic>motor/heartbeat</topic>
            <topic>diagnostics</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>parameter_events</topic>
            <topic>motor/state</topic>
            <topic>tunnel/state</topic>
            <topic>ft/status</topic>
            <topic>ft/tare_offsets</topic>
            <topic>motor/wingbeat</topic>
            <topic>ft/wrench_block</topic>
            <topic>analysis/stability</topic>
            <topic>analysis/window_stop</topic>
            <topic>recorder/trials</topic>
            <topic>recorder/disk</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>sweep/pause</service>
            <service>sweep/resume</service>
            <service>sweep/confirm_rig_change</service>
          </services>
          <services request="ALLOW">
            <service>tunnel/set_wind_speed</service>
            <service>motor/set_pitch</service>
            <service>motor/set_wingbeat</service>
            <service>motor/stop</service>
            <service>daq_node/tare</service>
            <service>daq_node/set_parameters</service>
          </services>
          <actions execute="ALLOW">
            <action>sweep/run</action>
          </actions>
        </profile>
      </profiles>
    </enclave>
    <!-- the only node that confirms trials -->
    <enclave path="/flap/recorder_node">
      <profiles>
        <profile ns="/" node="recorder_node">
          <topics publish="ALLOW">
            <topic>rosout</topic>
            <topic>parameter_events</topic>
            <topic>recorder/trials</topic>
            <topic>diagnostics</topic>
            <topic>recorder/disk</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>parameter_events</topic>
            <topic>ft/wrench</topic>
            <topic>motor/wingbeat</topic>
            <topic>tunnel/state</topic>
            <topic>sweep/events</topic>
            <topic>sweep/drift_offsets</topic>
            <topic>rig/description</topic>
            <topic>ft/tare_offsets</topic>
            <topic>ft/status</topic>
            <topic>motor/state</topic>
            <topic>sweep/status</topic>
            <topic>analysis/trial_result</topic>
            <topic>analysis/stability</topic>
            <topic>analysis/window_stop</topic>
            <topic>diagnostics</topic>
            <topic>ft/wrench_block</topic>
            <topic>ft/analog</topic>
            <!-- always recorded: the rig model; extra_topics a lab adds need their own lines here -->
            <topic>robot_description</topic>
            <topic>joint_states</topic>
            <topic>tf_static</topic>
            <topic>tf</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <!-- live analysis -->
    <enclave path="/flap/analysis_node">
      <profiles>
        <profile ns="/" node="analysis_node">
          <topics publish="ALLOW">
            <topic>rosout</topic>
            <topic>parameter_events</topic>
            <topic>analysis/trial_result</topic>
            <topic>analysis/stability</topic>
            <topic>analysis/stability_table</topic>
            <topic>analysis/window_stop</topic>
            <topic>diagnostics</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>parameter_events</topic>
            <topic>ft/wrench_block</topic>
            <topic>motor/wingbeat</topic>
            <topic>tunnel/state</topic>
            <topic>sweep/events</topic>
            <topic>rig/description</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <!-- live view (read only) -->
    <enclave path="/flap/foxglove_node">
      <profiles>
        <profile ns="/" node="foxglove_node">
          <topics publish="ALLOW">
            <topic>rosout</topic>
            <topic>parameter_events</topic>
            <topic>diagnostics</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>parameter_events</topic>
            <topic>ft/wrench_block</topic>
            <topic>ft/status</topic>
            <topic>ft/tare_offsets</topic>
            <topic>motor/wingbeat</topic>
            <topic>motor/state</topic>
            <topic>tunnel/state</topic>
            <topic>sweep/events</topic>
            <topic>sweep/status</topic>
            <topic>rig/description</topic>
            <topic>analysis/trial_result</topic>
            <topic>analysis/stability</topic>
            <topic>diagnostics</topic>
            <topic>ft/wrench</topic>
            <!-- the rig for the 3D panel -->
            <topic>robot_description</topic>
            <topic>joint_states</topic>
            <topic>tf_static</topic>
            <topic>tf</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <!-- flap-monitor (read only) -->
    <enclave path="/flap/monitor">
      <profiles>
        <profile ns="/" node="monitor">
          <topics publish="ALLOW">
            <topic>rosout</topic>
            <topic>parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>parameter_events</topic>
            <topic>sweep/status</topic>
            <topic>ft/status</topic>
            <topic>analysis/trial_result</topic>
            <topic>analysis/stability</topic>
            <topic>analysis/stability_table</topic>
            <topic>rig/description</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <!-- flap-sweep: sends the goal -->
    <enclave path="/flap/sweep_client">
      <profiles>
        <profile ns="/" node="sweep_client">
          <topics publish="ALLOW">
            <topic>rosout</topic>
            <topic>parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>parameter_events</topic>
            <topic>sweep/status</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
          <services request="ALLOW">
            <service>sweep_node/get_parameters</service>
          </services>
          <actions call="ALLOW">
            <action>sweep/run</action>
          </actions>
        </profile>
      </profiles>
    </enclave>
    <!-- the lab's pitot, static pressure and temperature drivers (name your node tunnel_sensors, or edit) -->
    <enclave path="/flap/tunnel_sensors">
      <profiles>
        <profile ns="/" node="tunnel_sensors">
          <topics publish="ALLOW">
            <topic>rosout</topic>
            <topic>parameter_events</topic>
            <topic>tunnel/dynamic_pressure</topic>
            <topic>tunnel/static_pressure</topic>
            <topic>tunnel/temperature</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
  </enclaves>
</policy>
