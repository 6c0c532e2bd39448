"""Test-wide set-up: each pytest process talks ROS on its own domains, loopback only.

Set at import time so that every node process a test starts inherits it, and runs side by side
on one machine never see each other's topics. A run takes DOMAINS domains from a random base
(the same in every worker of a `pytest -n N` run): one for each worker, one for each module
that launches node processes (its own, so that nothing a module left running can answer the
next one), and a spare no one uses (ITS_TEST_SPARE_DOMAIN: "a domain with no simulation").
"""

import os
import pathlib
import random
import zlib

import pytest

TESTS = pathlib.Path(__file__).resolve().parent
WORKERS_MAX = 8
LAUNCHED = sorted(
    str(p.relative_to(TESTS.parent))
    for p in [*TESTS.glob("launch/test_*.py"), TESTS / "ui/test_page.py"]
)
DOMAINS = WORKERS_MAX + len(LAUNCHED) + 1


def _base() -> int:
    run = os.environ.get("PYTEST_XDIST_TESTRUNUID")  # the same in every worker of a run
    if run is None:
        return random.SystemRandom().randint(1, 102 - DOMAINS)
    return 1 + zlib.crc32(run.encode()) % (102 - DOMAINS)


BASE = _base()
WORKER = int(os.environ.get("PYTEST_XDIST_WORKER", "gw0").removeprefix("gw")) % WORKERS_MAX
os.environ["ROS_DOMAIN_ID"] = str(BASE + WORKER)
os.environ["ITS_TEST_SPARE_DOMAIN"] = str(BASE + DOMAINS - 1)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RCUTILS_LOGGING_BUFFERED_STREAM", "0")


@pytest.fixture(scope="module", autouse=True)
def _module_domain(request):
    """A module that launches node processes talks on a domain of its own (set before its
    module fixtures start anything: autouse fixtures come first)."""
    path = str(pathlib.Path(request.node.path).resolve().relative_to(TESTS.parent))
    if path not in LAUNCHED:
        yield
        return
    os.environ["ROS_DOMAIN_ID"] = str(BASE + WORKERS_MAX + LAUNCHED.index(path))
    yield
    os.environ["ROS_DOMAIN_ID"] = str(BASE + WORKER)


@pytest.hookimpl(tryfirst=True)  # before xdist reads the groups off the markers
def pytest_collection_modifyitems(config, items):
    """The tests that launch node processes take both cores in bursts: under `pytest -n 2
    --dist loadgroup` they run one after another on one worker while the other worker takes the
    rest; first, as the longest chain."""

    def launches(item) -> bool:
        return str(item.path.relative_to(TESTS.parent)) in LAUNCHED

    for item in items:
        if launches(item):
            item.add_marker(pytest.mark.xdist_group("system"))
    items.sort(key=lambda item: not launches(item))  # stable: each part keeps its order
