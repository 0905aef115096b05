# The default node set.
# name: ROS node name; module: python -m <module>; lockstep: the simulator
# waits for this node each tick; sim_time: the node's ROS clock follows /clock
# (use_sim_time; off: no visarm node reads the ROS clock, stamps come from the
# messages, and /clock would cost every node one more message each tick);
# process: nodes naming the same process share one OS process (visarm_ros.container:
# one executor; a message between them stays in the process), a node without it
# has its own. "loop" holds the simulator and the nodes that answer each of its
# ticks: a tick and its answers stay in one process (README, "Nodes sharing a
# process": less wall time and CPU in lockstep, more frames estimated in real
# time, the estimates bit for bit the same). lockstep_process: the process in a
# lockstep run (visarm run, visarm up --lockstep) instead. The tracker and the
# estimator share "vision" in lockstep, where the protocol orders their work
# anyway (a 10 s run: 17.5-17.7 instead of 20.4-21.9 s of wall, 22.2-22.4 instead
# of 23.9-25.5 CPU-s), and stay apart in real time: together they get one
# process's share of a short CPU, and real time with two cameras estimated fewer
# frames. A node that shares a process keeps its own name; give it a process of
# its own (delete its process: and lockstep_process:) to rename it or to kill it
# alone.
nodes:
  - {name: sim_hardware,    module: visarm_sim_hardware,    lockstep: false, sim_time: false, process: loop}
  - {name: camera_sim,      module: visarm_camera_sim,      lockstep: true,  sim_time: false}
  - {name: marker_tracker,  module: visarm_marker_tracker,  lockstep: true,  sim_time: false, lockstep_process: vision}
  - {name: state_estimator, module: visarm_state_estimator, lockstep: true,  sim_time: false, lockstep_process: vision}
  - {name: contact_detector, module: visarm_contact_detector, lockstep: true, sim_time: false, process: loop}
  - {name: constraint_explorer, module: visarm_constraint_explorer, lockstep: true, sim_time: false, process: loop}
  - {name: controller,      module: visarm_controller,      lockstep: true,  sim_time: false, process: loop}
  - {name: foxglove_bridge, module: visarm_foxglove_bridge, lockstep: false, sim_time: false}
  - {name: recorder,        module: visarm_recorder,        lockstep: false, sim_time: false}
