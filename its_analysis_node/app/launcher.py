"""Start several node processes, prefix their output with their names, stop them together.

There is no ros2 launch here; this is the small part of it ITS needs. Each process runs in its
own session, so Ctrl-C reaches only the launcher, which then asks every process to stop
(SIGINT, then SIGTERM, then SIGKILL after a grace period): the producers first, so that a
recorder still receives and writes everything they sent, then the others. When a process ends
by itself, the others are stopped too; the launcher exits non-zero and names it unless it
ended with code 0.
"""

from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
import sys
import threading
import time


@dataclasses.dataclass
class ProcessSpec:
    """name: shown before each output line; argv: the command; env: extra variables;
    stops_first: a producer (the simulation), stopped and waited for before the others, so that
    they (the recorder) receive everything it sent."""

    name: str
    argv: list[str]
    env: dict[str, str] = dataclasses.field(default_factory=dict)
    stops_first: bool = False


class Launcher:
    def __init__(
        self, specs: list[ProcessSpec], *, out=None, grace: float = 5.0, drain: float = 1.0
    ):
        self.specs = specs
        self.out = out or sys.stdout
        self.grace = grace
        self.drain = drain  # after a normal end, time for the others to handle what is queued
        self.processes: dict[str, subprocess.Popen] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        width = max(len(s.name) for s in specs)
        self._prefix = {s.name: f"[{s.name}]".ljust(width + 3) for s in specs}

    def _print(self, name: str, line: str):
        with self._lock:
            self.out.write(f"{self._prefix[name]}{line}")
            if not line.endswith("\n"):
                self.out.write("\n")
            self.out.flush()

    def _pump(self, name: str, stream):
        for line in iter(stream.readline, ""):
            self._print(name, line)
        stream.close()

    def run(self) -> int:
        """Start everything, wait until one process ends or a signal arrives, stop the rest.
        Returns 0 when the first process to end ended with 0 (or on Ctrl-C), else 1."""
        previous = {
            s: signal.signal(s, lambda *_: self._stop.set())
            for s in (signal.SIGINT, signal.SIGTERM)
        }
        pumps = []
        try:
            for spec in self.specs:
                # unbuffered Python and ROS logging, so lines interleave as they happen
                env = {
                    **os.environ,
                    "PYTHONUNBUFFERED": "1",
                    "RCUTILS_LOGGING_BUFFERED_STREAM": "0",
                    "RCUTILS_COLORIZED_OUTPUT": "0",
                    **spec.env,
                }
                process = subprocess.Popen(
                    spec.argv,
                    stdout=subprocess.PIPE,
                    stderr=subprocess.STDOUT,
                    text=True,
                    env=env,
                    start_new_session=True,
                    bufsize=1,
                )
                self.processes[spec.name] = process
                pump = threading.Thread(
                    target=self._pump, args=(spec.name, process.stdout), daemon=True
                )
                pump.start()
                pumps.append(pump)
            ended = None
            while ended is None and not self._stop.is_set():
                for name, process in self.processes.items():
                    if process.poll() is not None:
                        ended = name
                        break
                else:
                    time.sleep(0.05)
            if ended is not None and self.processes[ended].returncode == 0:
                self._stop.wait(self.drain)
            self.stop_all()
            for pump in pumps:
                pump.join(timeout=2.0)
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)
        if ended is None:
            return 0  # stopped by a signal, everything shut down
        code = self.processes[ended].returncode
        if code == 0:
            others = ", ".join(n for n in self.processes if n != ended) or "nothing else"
            self._print(ended, f"finished; stopped {others}")
            return 0
        reason = f"signal {-code}" if code < 0 else f"exit code {code}"
        with self._lock:
            self.out.write(f"its launch: {ended} died ({reason}); stopped the others\n")
            self.out.flush()
        return 1

    def stop_all(self):
        """Ask every running process to stop, the producers first (each group escalating after
        the grace period), then the rest."""
        first = {s.name for s in self.specs if s.stops_first}
        self._stop_group([p for n, p in self.processes.items() if n in first])
        self._stop_group([p for n, p in self.processes.items() if n not in first])

    def _stop_group(self, processes: list[subprocess.Popen]):
        for sig, wait in (
            (signal.SIGINT, self.grace),
            (signal.SIGTERM, 2.0),
            (signal.SIGKILL, 2.0),
        ):
            alive = [p for p in processes if p.poll() is None]
            if not alive:
                return
            for process in alive:
                try:
                    os.killpg(process.pid, sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + wait
            while time.monotonic() < deadline and any(p.poll() is None for p in alive):
                time.sleep(0.05)
