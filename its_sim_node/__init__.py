"""ITS simulation: the thin-shell physics core (`its_sim_node.physics`, no ROS) and the
ROS 2 simulation node, recorder, launcher and `its` command line."""
