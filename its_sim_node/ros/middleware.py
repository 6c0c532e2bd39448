"""The DDS settings ITS runs with: its Fast DDS profile (fastdds.xml) for every participant of
the process, unless the user names profiles of their own.

Fast DDS (the default RMW) asks a reliable reader to acknowledge what it has received only in
a heartbeat, which its writers send every 3 s, or with the data once about 200 kB have gone
out. A simulation stepping as fast as its readers take the frames waits for their
acknowledgements (ros/node.py), and so do a node's orderly stop and a recording's end: with
small frames each of those waits took seconds. The profile makes the heartbeat 10 ms while
something is unacknowledged; when everything is, a writer sends none.

Fast DDS reads the profile once, when the process's first participant is made; so the entry
points call `use_profiles()` before they start rclpy (ros/runner.py for every node, the Client
for every command and test), and a library user making participants of their own may. Importing
changes nothing. Other RMWs ignore the variable.
"""

from __future__ import annotations

import os
import pathlib

PROFILES = pathlib.Path(__file__).with_name("fastdds.xml")
VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")  # 2.x, 3.x


def use_profiles() -> str:
    """Point Fast DDS at ITS's profile unless a profiles file is named already; the file in
    use."""
    for variable in VARIABLES:
        if os.environ.get(variable):
            return os.environ[variable]
    os.environ[VARIABLES[0]] = str(PROFILES)
    return str(PROFILES)
