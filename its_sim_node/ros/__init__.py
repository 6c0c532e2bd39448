"""The simulation over ROS 2: the `its_sim` node, message conversions, parameter descriptors,
topic names, QoS, the shared `main()` and a client for the command line and tests."""
