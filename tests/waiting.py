"""Waiting in tests: for an event, with a deadline and a message that says what did not happen.

The only module of the suite that sleeps (tests/test_suite.py checks): `until` polls a condition
a process outside the test makes true (a file written, a line printed, a child started),
`quiet_for` measures a span of time in which something must not happen, and `Sampled` follows a
quantity over time. Conditions the test's own ROS node sees are waited for by spinning it
(`Client.spin_until`), which these do too when given the client."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

POLL = 0.02  # [s] between two looks at a condition outside this process
# [s] the deadline of a launched test's client: a system of node processes coming up, or a request
# answered, on a 2-core machine that runs another launched test beside it (a deadline costs
# nothing when the event comes sooner)
SYSTEM_DEADLINE = 60.0


def until(condition: Callable[[], object], what, *, timeout: float = 15.0, client=None):
    """The condition's first true value; AssertionError naming `what` (a text, or a function
    giving one, called when the deadline passes) after `timeout` seconds. With a client, its
    node spins while waiting (its callbacks can make the condition true)."""
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            text = what() if callable(what) else what
            raise AssertionError(f"timed out after {timeout:g} s waiting for {text}")
        if client is not None:
            client.executor.spin_once(timeout_sec=POLL)
        else:
            time.sleep(POLL)


def quiet_for(seconds: float, happened: Callable[[], object], what: str, *, client=None):
    """Measure `seconds` in which `happened()` must stay false (a frame while paused, a draw of
    a still scene); AssertionError naming `what` at once if it does not."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        assert not happened(), f"{what} within {seconds:g} s"
        if client is not None:
            client.executor.spin_once(timeout_sec=POLL)
        else:
            time.sleep(POLL)
    assert not happened(), f"{what} within {seconds:g} s"


class Sampled:
    """`read()` sampled every `period` seconds on a thread of its own, each sample with the
    time.time_ns() it was taken at, until stop(): a quantity outside this process followed
    over time (how long a process waited for a core). read() returning None ends sampling."""

    def __init__(self, read: Callable[[], object], period: float = POLL):
        self.samples: list[tuple[int, object]] = []
        self._stop = threading.Event()
        self._read, self._period = read, period
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.is_set():
            value = self._read()
            if value is None:
                return
            self.samples.append((time.time_ns(), value))
            time.sleep(self._period)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()

    def between(self, start_ns: int, end_ns: int):
        """The change of the value from the last sample at or before start_ns (the first
        sample, if none is) to the last sample at or before end_ns; 0 without samples."""
        if not self.samples:
            return 0
        before = [v for t, v in self.samples if t <= start_ns] or [self.samples[0][1]]
        upto = [v for t, v in self.samples if t <= end_ns] or [self.samples[0][1]]
        return upto[-1] - before[-1]
