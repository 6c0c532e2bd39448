"""What a user gives and asks, without ROS: scene files (`spec`), run options (`options`),
every parameter by name (`parameters`) and a running scene with its requests (`session`)."""
