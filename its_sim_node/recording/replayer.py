"""`its replay FILE.mcap`: republish a recording with its recorded timing.

Messages go out on their recorded topics with the recorded durability (latched topics latched),
paced by log time (times `--rate`), so the analysis node and the Rerun view work on a replay as
on a live run. /its/replay/play, /its/replay/pause (std_srvs/Trigger) and /its/replay/seek
(its_msgs/Seek) control it; progress is printed every second.
"""

from __future__ import annotations

import sys
import time

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from its_msgs.srv import Seek

from ..errors import UsageError
from ..ros import runner
from ..ros.services import keep_replies
from . import bag, schemas
from ..ros.definitions import message_class


class ReplayNode(Node):
    def __init__(
        self,
        path,
        *,
        rate: float = 1.0,
        start: float = 0.0,
        loop: bool = False,
        context=None,
        clock=time.monotonic,
        out=sys.stderr,
    ):
        summary = bag.summarize(path)
        self.path, self.rate, self.loop, self.clock, self.out = path, rate, loop, clock, out
        self.start_ns, self.end_ns = summary["start"], summary["end"]
        self.duration = summary["duration"]
        # summarize checked it; laid out as this ITS's messages, whatever its_msgs wrote it
        self._records = [r.in_current_layout() for r in bag.read_records(path, checked=True)]
        if not self._records:
            raise bag.RecordingError(f"{path} holds no messages; nothing to replay")
        if not 0 <= start <= self.duration:
            raise bag.RecordingError(
                f"--start {start:g} s is outside {path}, which holds {self.duration:.3f} s of "
                f"messages; allowed 0..{self.duration:.3f}"
            )
        for line in schemas.described(summary["differences"]):
            print(f"its replay: note: written by an earlier ITS: {line}", file=out)
        super().__init__("its_replay", context=context)  # the file is readable: a node
        self._latched = set()
        self._outlets = {}
        for record in self._records:
            if record.topic in self._outlets:
                continue
            topic = summary["topics"][record.topic]
            latched = "transient_local" in topic["durability"]
            if latched:
                self._latched.add(record.topic)
            qos = QoSProfile(
                history=HistoryPolicy.KEEP_LAST,
                depth=1000 if latched else 100,
                reliability=ReliabilityPolicy.RELIABLE,
                durability=DurabilityPolicy.TRANSIENT_LOCAL
                if latched
                else DurabilityPolicy.VOLATILE,
            )
            self._outlets[record.topic] = self.create_publisher(
                message_class(record.type_name), record.topic, qos
            )
        self.finished = False
        self.paused = False
        self._resume_at = None
        self._wait_for_subscribers = False
        self.published = 0
        self.create_service(Trigger, "/its/replay/play", self._srv_play)
        self.create_service(Trigger, "/its/replay/pause", self._srv_pause)
        self.create_service(Seek, "/its/replay/seek", self._srv_seek)
        keep_replies(self)  # no reply lost to discovery (ros/services.py)
        self._seek(start)
        self._last_report = clock()
        self.create_timer(0.001, self._tick)

    def _seek(self, seconds: float):
        """Continue from `seconds` after the start; the latched topics get their last message
        before that point at once."""
        target = self.start_ns + int(seconds * 1e9)
        self._index = 0
        last_latched = {}
        while self._index < len(self._records) and self._records[self._index].log_time < target:
            record = self._records[self._index]
            if record.topic in self._latched:
                last_latched[record.topic] = record
            self._index += 1
        for record in last_latched.values():
            self._outlets[record.topic].publish(record.data)
        self._anchor_log = target
        self._anchor_wall = self.clock()

    def hold(self, seconds: float, *, until_subscribed: bool = False):
        """Publish nothing for `seconds` (or, until_subscribed, until every topic that is not
        latched has a subscriber, at most that long), then start (or go on) from where it
        stands."""
        self._wait_for_subscribers = until_subscribed
        if seconds > 0:
            self.paused = True
            self._resume_at = self.clock() + seconds

    def position(self) -> float:
        """Seconds of the recording replayed so far."""
        if self._index >= len(self._records):
            return self.duration
        return (self._records[self._index].log_time - self.start_ns) / 1e9

    def subscribed(self) -> bool:
        """Whether every topic that is not latched has a subscriber."""
        return all(
            outlet.get_subscription_count()
            for topic, outlet in self._outlets.items()
            if topic not in self._latched
        )

    def _tick(self):
        due = self._resume_at is not None and (
            self.clock() >= self._resume_at or (self._wait_for_subscribers and self.subscribed())
        )
        if due:
            self._wait_for_subscribers = False
            self._resume_at = None
            self._srv_play(None, Trigger.Response())
        if self.paused or self.finished:
            return
        now = self.clock()
        due = self._anchor_log + int((now - self._anchor_wall) * self.rate * 1e9)
        while self._index < len(self._records) and self._records[self._index].log_time <= due:
            record = self._records[self._index]
            self._outlets[record.topic].publish(record.data)
            self.published += 1
            self._index += 1
        if now - self._last_report >= 1.0:
            self._last_report = now
            print(
                f"replay: {self.position():.1f} / {self.duration:.1f} s "
                f"({100 * self.position() / max(self.duration, 1e-9):.0f} %)",
                file=self.out,
                flush=True,
            )
        if self._index >= len(self._records):
            if self.loop:
                self._seek(0.0)
            else:
                self.finished = True

    def _srv_play(self, request, response):
        if self.paused:
            self.paused = False
            self._anchor_log = self._records[min(self._index, len(self._records) - 1)].log_time
            self._anchor_wall = self.clock()
        response.success, response.message = True, f"playing from {self.position():.3f} s"
        return response

    def _srv_pause(self, request, response):
        self.paused = True
        response.success, response.message = True, f"paused at {self.position():.3f} s"
        return response

    def _srv_seek(self, request, response):
        if not 0.0 <= request.time <= self.duration:
            response.success = False
            response.message = (
                f"time {request.time:g} s is outside the recording; allowed "
                f"0..{self.duration:.3f} s"
            )
            return response
        self._seek(request.time)
        self.finished = False
        response.success, response.message = True, f"at {request.time:.3f} s"
        return response


def _parser():
    import argparse

    parser = argparse.ArgumentParser(
        prog="its replay",
        description=(
            "Republish a recording with its recorded timing (paced by log time). "
            "/its/replay/play, /its/replay/pause and /its/replay/seek control it."
        ),
    )
    parser.add_argument("file", help="an .mcap recording")
    parser.add_argument("--rate", type=float, default=1.0, help="speed factor (default 1)")
    parser.add_argument("--start", type=float, default=0.0, help="start this far in [s]")
    parser.add_argument("--loop", action="store_true", help="start again at the end")
    parser.add_argument(
        "--delay",
        type=float,
        default=0.5,
        help="wait this long before publishing, so that subscribers discover "
        "the replay's topics first [s] (default 0.5)",
    )
    parser.add_argument(
        "--wait-for-subscribers",
        action="store_true",
        help="with --delay: start as soon as every state topic has a subscriber, waiting at "
        "most the delay",
    )
    return parser


def main(argv=None) -> int:
    def build(args):
        if not args.rate > 0:
            raise UsageError(f"--rate {args.rate} must be > 0")
        node = ReplayNode(args.file, rate=args.rate, start=args.start, loop=args.loop)
        node.hold(args.delay, until_subscribed=args.wait_for_subscribers)
        return node

    def finish(node) -> int:
        print(f"its replay: published {node.published} messages", file=sys.stderr)
        return 0

    return runner.run(
        "its replay",
        _parser(),
        build,
        argv,
        done=lambda node: node.finished,
        period=0.01,
        linger=0.2,
        after=finish,
    )
