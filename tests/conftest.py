"""Test-wide set-up: each pytest process talks ROS on its own domain, loopback only.

Set at import time so that every node process a test starts inherits it, and runs side by side
on one machine never see each other's topics. The workers of one `pytest -n N` run share a
random base and take the domains after it, one each, so they never meet either.
"""

import os
import random
import zlib

WORKERS_MAX = 8  # domains a run may take: base + worker number


def _domain() -> int:
    run = os.environ.get("PYTEST_XDIST_TESTRUNUID")  # the same in every worker of a run
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")  # gw0, gw1, ...
    if run is None:
        return random.SystemRandom().randint(1, 101)
    base = 1 + zlib.crc32(run.encode()) % (101 - WORKERS_MAX)
    return base + int(worker.removeprefix("gw")) % WORKERS_MAX


os.environ["ROS_DOMAIN_ID"] = str(_domain())
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RCUTILS_LOGGING_BUFFERED_STREAM", "0")


# The tests that launch a system of node processes (tests/launch, the page in a browser): each
# takes both cores in bursts, so under `pytest -n 2 --dist loadgroup` they run one after another
# on one worker while the other worker takes the rest; first, as the longest chain.
SYSTEM = ("tests/launch/", "tests/ui/test_page.py")


def pytest_collection_modifyitems(config, items):
    import pytest

    def launches(item) -> bool:
        return item.nodeid.startswith(SYSTEM) or f"tests/{item.nodeid}".startswith(SYSTEM)

    for item in items:
        if launches(item):
            item.add_marker(pytest.mark.xdist_group("system"))
    items.sort(key=lambda item: not launches(item))  # stable: each part keeps its order
