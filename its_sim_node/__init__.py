"""ITS simulation: the thin-shell physics core (`its_sim_node.physics`, no ROS) and its ROS 2 node."""
