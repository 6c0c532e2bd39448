"""The one `main()` of every ITS node: arguments, rclpy, the node, the loop, the exit code.

    def main(argv=None) -> int:
        return runner.run("its sim", parser, lambda args: SimNode(...), argv)

Arguments the parser does not know are handed to rclpy (`--ros-args ...`). The node lives in
rclpy's default context. SIGINT and SIGTERM ask for an orderly stop: the loop ends, and the node
keeps spinning until `unsettled(node)`, what it still owes, is "" (the simulation: every frame
sent acknowledged by its readers; the recorder: every frame received written) or STOP_GRACE
has passed, when it warns with what is left; a second signal stops at once. An `ITSError`
while the node is built is printed as one line and exits 2; the node, its executor and rclpy
are torn down exactly once.
"""

from __future__ import annotations

import signal
import sys
import threading
import time

import rclpy
from rclpy.signals import SignalHandlerOptions

from ..errors import ITSError
from . import middleware

STOP_GRACE = 3.0  # [s] the longest a node settles after it was asked to stop


def run(
    prog: str,
    parser,
    build,
    argv=None,
    *,
    done=lambda node: False,
    unsettled=lambda node: "",
    period: float = 0.1,
    linger: float = 0.0,
    after=lambda node: 0,
    rebuild=lambda node: False,
) -> int:
    """Parse argv, start rclpy, build(args) the node, spin it until Ctrl-C or done(node), then
    until unsettled(node), what it has left undone, is "" (or the node warns with it), and
    return after(node) (or 2 if building it failed). When rebuild(node) turns true instead, the
    node and its context are torn down and both made again (a new DDS participant)."""
    args, ros_args = parser.parse_known_args(argv)
    middleware.use_profiles()  # before the process's first participant
    stop = _StopRequest()
    try:
        while True:
            rclpy.init(
                args=["--ros-args", *ros_args] if ros_args else None,
                signal_handler_options=SignalHandlerOptions.NO,  # ours: stop in order (below)
            )
            try:
                node = build(args)
            except ITSError as error:
                print(f"{prog}: {error}", file=sys.stderr)
                rclpy.try_shutdown()
                return 2
            spin(
                node,
                done=lambda node=node: stop.requested or done(node) or rebuild(node),
                unsettled=lambda node=node: unsettled(node),
                period=period,
                linger=linger,
            )
            if stop.requested or not rebuild(node):
                break
    finally:
        stop.restore()
    return after(node)


class _StopRequest:
    """SIGINT and SIGTERM set `requested`; a second one raises KeyboardInterrupt (stop now)."""

    def __init__(self):
        self._event = threading.Event()
        self._previous = {
            s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)
        }

    @property
    def requested(self) -> bool:
        return self._event.is_set()

    def _on_signal(self, signum, frame):
        if self._event.is_set():
            raise KeyboardInterrupt
        self._event.set()

    def restore(self):
        for s, handler in self._previous.items():
            signal.signal(s, handler)


def spin(
    node,
    *,
    context=None,
    done=lambda: False,
    unsettled=lambda: "",
    period: float = 0.1,
    linger: float = 0.0,
):
    """Run a node until the context's shutdown or done() is true, then on until unsettled(),
    what it has left undone, is "" (at most STOP_GRACE; past it the node warns with it) and
    for `linger` seconds more (for reliable deliveries to complete); then tear it down (the
    executor, the node, rclpy) exactly once."""
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        while rclpy.ok(context=context) and not done():
            executor.spin_once(timeout_sec=period)
        end = time.monotonic() + STOP_GRACE
        while rclpy.ok(context=context):
            left = unsettled()
            if not left:
                break
            if time.monotonic() >= end:
                node.get_logger().warn(f"stopping after {STOP_GRACE:g} s with {left}")
                break
            executor.spin_once(timeout_sec=0.02)
        end = time.monotonic() + linger
        while rclpy.ok(context=context) and time.monotonic() < end:
            executor.spin_once(timeout_sec=min(period, linger))
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    except Exception:
        # SIGINT or SIGTERM shut the context down while a callback ran, and what it was doing
        # (publishing, replying) failed for that: the orderly shutdown it was asked for
        if rclpy.ok(context=context):
            raise
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
