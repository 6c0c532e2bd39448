"""Recordings: rosbag2-layout MCAP files (`bag`, the only module that imports mcap), the
recorder and replayer nodes, re-simulation (`resim`) and `its info`."""
