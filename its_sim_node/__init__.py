"""ITS simulation, by layer: `physics` (the thin-shell core, no ROS), `scene` (scene files,
parameters, the running session), `ros` (the `its_sim` node), `recording` (MCAP recordings,
re-simulation). `errors` holds the one error root every layer raises from."""
