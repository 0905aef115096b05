# A real arm: no simulator, no camera simulation. Camera images come from the cell's drivers
# (per camera image_topic / camera_info_topic in the scenario); commands leave through the
# arm_bridge to the arm's ros2_control controller (its parameters: controller, interface,
# joint_order). Everything runs on the wall clock, in real time (no lockstep).
nodes:
  - {name: marker_tracker,  module: visarm_marker_tracker}
  - {name: state_estimator, module: visarm_state_estimator}
  - {name: contact_detector, module: visarm_contact_detector}
  - {name: constraint_explorer, module: visarm_constraint_explorer}
  - {name: controller,      module: visarm_controller}
  - {name: arm_bridge,      module: visarm_arm_bridge}
  - {name: recorder,        module: visarm_recorder}
