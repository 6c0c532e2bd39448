"""The analysis package's ROS nodes: `its_analysis` (histograms and cache), `its_viewer` (the
Rerun bridge), their message conversions and the cache filled from a recording."""
