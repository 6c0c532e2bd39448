"""The one `main()` of every ITS node: arguments, rclpy, the node, the loop, the exit code.

    def main(argv=None) -> int:
        return runner.run("its sim", parser, lambda args: SimNode(...), argv)

Arguments the parser does not know are handed to rclpy (`--ros-args ...`). The node lives in
rclpy's default context, whose signal handlers turn SIGINT and SIGTERM into an orderly
shutdown (a recorder closes its file). An `ITSError` while the node is built is printed as
one line and exits 2; Ctrl-C or the end condition ends the loop, and the node, its executor
and rclpy are torn down exactly once.
"""

from __future__ import annotations

import sys
import time

import rclpy

from ..errors import ITSError


def run(
    prog: str,
    parser,
    build,
    argv=None,
    *,
    done=lambda node: False,
    period: float = 0.1,
    linger: float = 0.0,
    after=lambda node: 0,
) -> int:
    """Parse argv, start rclpy, build(args) the node, spin it until Ctrl-C or done(node), and
    return after(node) (or 2 if building it failed)."""
    args, ros_args = parser.parse_known_args(argv)
    rclpy.init(args=["--ros-args", *ros_args] if ros_args else None)
    try:
        node = build(args)
    except ITSError as error:
        print(f"{prog}: {error}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    spin(node, done=lambda: done(node), period=period, linger=linger)
    return after(node)


def spin(node, *, context=None, done=lambda: False, period: float = 0.1, linger: float = 0.0):
    """Run a node until Ctrl-C, the context's shutdown, or done() is true (then on for
    `linger` seconds, for reliable deliveries to complete); then tear it down (the executor,
    the node, rclpy) exactly once."""
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        while rclpy.ok(context=context) and not done():
            executor.spin_once(timeout_sec=period)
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
