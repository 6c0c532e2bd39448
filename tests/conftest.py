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

from its_sim_node.ros import middleware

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
# Two workers share the two cores with the node processes they launch: an OpenMP thread of a
# parallel kernel that spins while it waits for work (libgomp's default) takes the core another
# worker's processes need. Waiting passively, the suite took 132 and 132 s against 153 and 138 s
# (alternating runs here, 2026-12-24). A step alone is faster spinning, so ITS keeps the default.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
middleware.use_profiles()  # the tests' own nodes with ITS's DDS profile, as every ITS process


def _launching(path) -> str | None:
    """The test module's path from the checkout (as LAUNCHED has it) if it launches node
    processes, else None."""
    module = str(pathlib.Path(path).resolve().relative_to(TESTS.parent))
    return module if module in LAUNCHED else None


@pytest.fixture(scope="module", autouse=True)
def _module_domain(request):
    """A module that launches node processes talks on a domain of its own (set before its
    module fixtures start anything: autouse fixtures come first)."""
    module = _launching(request.node.path)
    if module is None:
        yield
        return
    os.environ["ROS_DOMAIN_ID"] = str(BASE + WORKERS_MAX + LAUNCHED.index(module))
    yield
    os.environ["ROS_DOMAIN_ID"] = str(BASE + WORKER)


@pytest.hookimpl(tryfirst=True)  # before xdist reads the groups off the markers
def pytest_collection_modifyitems(config, items):
    """Under `pytest -n 2 --dist loadgroup` each module that launches node processes runs whole
    on one worker (its module fixtures start one system; it has its own domain), two such
    modules side by side at most, the rest shared out among the workers between them; the
    launching modules first, the longest ones first, as the longest chains."""
    rank = {}
    for item in items:
        module = _launching(item.path)
        if module is not None:
            item.add_marker(pytest.mark.xdist_group(module))
        in_order = module in LONGEST
        rank[item.nodeid] = LONGEST.index(module) if in_order else len(LONGEST) + (module is None)
    items.sort(key=lambda item: rank[item.nodeid])


# The launching modules by their time alone (make test here, 2026-12-24), the longest first: a
# long one started last would run alone at the end.
LONGEST = [
    "tests/launch/test_hosts.py",
    "tests/launch/test_recording.py",
    "tests/ui/test_page.py",
    "tests/launch/test_stop_and_crash.py",
    "tests/launch/test_bad_input.py",
    "tests/launch/test_sim_node.py",
    "tests/launch/test_sweep.py",
    "tests/launch/test_launcher.py",
    "tests/launch/test_sweep_hosts.py",
    "tests/launch/test_sim_nodes.py",
    "tests/launch/test_analysis.py",
]
