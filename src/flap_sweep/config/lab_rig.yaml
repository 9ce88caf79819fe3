# The lab's rig (Gissler & Breuer): ROS 2 parameter file for `--params-file` and
# lab_rig.launch.py. Values from the lab's public code and the vendors' references; every
# value marked "confirm on the rig" must be checked before the first night.
recorder_node:
  ros__parameters:
    storage: mcap
    fsync: true            # a night's data: flush segments to disk, not only to the page cache
analysis_node:
  ros__parameters:
    input: block
sweep_node:
  ros__parameters:
    rig_mode: operator     # wings on/off and body changes are done by hand, confirmed on /sweep/confirm_rig_change
