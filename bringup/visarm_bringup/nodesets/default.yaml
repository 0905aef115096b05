# The default node set: every node is its own OS process.
# name: ROS node name; module: python -m <module>; lockstep: the simulator
# waits for this node each tick; sim_time: the node's ROS clock follows /clock
# (use_sim_time; off: no visarm node reads the ROS clock, stamps come from the
# messages, and /clock would cost every node one more message each tick).
nodes:
  - {name: sim_hardware,    module: visarm_sim_hardware,    lockstep: false, sim_time: false}
  - {name: camera_sim,      module: visarm_camera_sim,      lockstep: true,  sim_time: false}
  - {name: marker_tracker,  module: visarm_marker_tracker,  lockstep: true,  sim_time: false}
  - {name: state_estimator, module: visarm_state_estimator, lockstep: true,  sim_time: false}
  - {name: contact_detector, module: visarm_contact_detector, lockstep: true, sim_time: false}
  - {name: constraint_explorer, module: visarm_constraint_explorer, lockstep: true, sim_time: false}
  - {name: controller,      module: visarm_controller,      lockstep: true,  sim_time: false}
  - {name: foxglove_bridge, module: visarm_foxglove_bridge, lockstep: false, sim_time: false}
  - {name: recorder,        module: visarm_recorder,        lockstep: false, sim_time: false}
