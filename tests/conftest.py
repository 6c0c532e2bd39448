"""Test-wide set-up: each pytest run talks ROS on its own random domain, loopback only.

Set at import time so that every node process a test starts inherits it, and parallel runs on
one machine never see each other's topics.
"""

import os
import random

os.environ["ROS_DOMAIN_ID"] = str(random.SystemRandom().randint(1, 101))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RCUTILS_LOGGING_BUFFERED_STREAM", "0")
