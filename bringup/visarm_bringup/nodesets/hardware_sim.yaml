# The hardware node set against stand-ins that know nothing of visarm: sim_hardware as a
# ros2_control driver (commands on /forward_position_controller/commands, no ticks, the wall
# clock) and camera_sim as the camera drivers. Real time only.
nodes:
  - name: sim_hardware
    module: visarm_sim_hardware
    params: {command_interface: ros2_control}
  - {name: camera_sim,      module: visarm_camera_sim}
  - {name: marker_tracker,  module: visarm_marker_tracker}
  - {name: state_estimator, module: visarm_state_estimator}
  - {name: contact_detector, module: visarm_contact_detector}
  - {name: constraint_explorer, module: visarm_constraint_explorer}
  - {name: controller,      module: visarm_controller}
  - {name: arm_bridge,      module: visarm_arm_bridge}
  - {name: recorder,        module: visarm_recorder}
