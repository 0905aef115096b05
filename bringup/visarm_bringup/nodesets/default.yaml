# The default node set: every node is its own OS process.
# name: ROS node name; module: python -m <module>; lockstep: the simulator
# waits for this node each tick; sim_time: node runs on /clock.
nodes:
  - {name: sim_hardware,    module: visarm_sim_hardware,    lockstep: false, sim_time: false}
  - {name: camera_sim,      module: visarm_camera_sim,      lockstep: true,  sim_time: true}
  - {name: marker_tracker,  module: visarm_marker_tracker,  lockstep: true,  sim_time: true}
  - {name: state_estimator, module: visarm_state_estimator, lockstep: true,  sim_time: true}
  - {name: contact_detector, module: visarm_contact_detector, lockstep: true, sim_time: true}
  - {name: constraint_explorer, module: visarm_constraint_explorer, lockstep: true, sim_time: true}
  - {name: controller,      module: visarm_controller,      lockstep: true,  sim_time: true}
  - {name: recorder,        module: visarm_recorder,        lockstep: false, sim_time: true}
