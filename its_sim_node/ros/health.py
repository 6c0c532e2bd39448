"""What the simulation node its_sim says of the system's health on /diagnostics (the ROS
convention: diagnostic_msgs/DiagnosticArray, read by `its status` and by rqt_robot_monitor):
the session (running, paused, or held for a lost part), each simulation part, and the readers
of the state topics, with those that went.

A node is gone when DDS no longer sees it: at once when it stops, or when its participant has
not been heard for the lease (4 s, ros/fastdds.xml) after its host vanished or was cut off.
"""

from __future__ import annotations

import socket
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from .parts import node_name
from .qos import LATCHED

DIAGNOSTICS = "/diagnostics"
PERIOD = 0.5  # [s] how often the readers are looked at; a status changed is published at once
REPEAT = 5.0  # [s] an unchanged status is published again this often (a monitor's heartbeat)
UNNAMED = "_NODE_NAME_UNKNOWN_"  # rmw's name for a reader whose node is not discovered yet
TRANSIENT = "its_cli"  # the node of an `its` command (ros/client.py): it reads and goes
OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


class Health:
    """Watches a simulation node's readers and parts; publishes their statuses."""

    def __init__(self, node, parts=None):
        self.node, self.parts = node, parts
        self.readers: set[str] = set()  # nodes reading a state topic now
        self.gone: dict[str, tuple[int, float]] = {}  # reader -> (frame, wall time) it went
        self._last: tuple = ()
        self._sent_at = 0.0
        self._pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS, LATCHED)
        node.create_timer(PERIOD, self._look)

    def _look(self) -> None:
        node = self.node
        names = {
            i.node_name
            for topic in node.state_topics
            for i in node.get_subscriptions_info_by_topic(topic)
            # a command's, for the moment it asks; or one DDS has not named yet
            if i.node_name != TRANSIENT and not i.node_name.startswith(UNNAMED)
        }
        frame = node.session.frame
        for name in self.readers - names:
            self.gone[name] = (frame, time.time())
            node.get_logger().warn(
                f"{name} no longer reads the states (gone at frame {frame}); the simulation "
                "goes on without it"
            )
        for name in names - self.readers:
            if self.gone.pop(name, None) is not None:
                node.get_logger().info(f"{name} reads the states again (from frame {frame})")
        self.readers = names
        statuses = self.statuses()
        key = tuple((s.level, s.name, s.message) for s in statuses)
        now = time.monotonic()
        if key != self._last or now - self._sent_at >= REPEAT:
            message = DiagnosticArray(status=statuses)
            message.header.stamp = node.get_clock().now().to_msg()
            self._pub.publish(message)
            self._last, self._sent_at = key, now

    def statuses(self) -> list[DiagnosticStatus]:
        return [self._session(), *self._parts(), self._readers()]

    def _status(self, level, what: str, message: str, **values) -> DiagnosticStatus:
        return DiagnosticStatus(
            level=level,
            name=f"{self.node.get_name()}: {what}",
            message=message,
            hardware_id=socket.gethostname(),
            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()],
        )

    def _session(self) -> DiagnosticStatus:
        session, parts = self.node.session, self.parts
        frame = session.frame
        if parts is not None and parts.lost:
            names = ", ".join(node_name(p) for p in sorted(parts.lost))
            return self._status(
                ERROR, "session", f"held at frame {frame}: {names} gone", frame=frame
            )
        if parts is not None and parts.failed:
            return self._status(ERROR, "session", f"stopped: {parts.failed}", frame=frame)
        state = "paused" if session.paused else "running"
        return self._status(OK, "session", f"{state} at frame {frame}", frame=frame)

    def _parts(self) -> list[DiagnosticStatus]:
        parts = self.parts
        if parts is None:
            return []
        out, now = [], time.monotonic()
        session = self.node.session
        for part in parts.coordinator.parts:
            share = ",".join(session.experiment_names[i] for i in parts.share(part))
            lost = parts.lost.get(part)
            if lost is None:
                answered = parts.coordinator.answered[part]
                message = f"steps {share}; carried out command {answered}"
                out.append(self._status(OK, f"part {node_name(part)}", message, steps=share))
                continue
            message = (
                f"gone since frame {lost.frame} ({_clock(lost.wall)}, {now - lost.since:.0f} s "
                f"ago): {share} not stepped; start it again with the same command"
            )
            out.append(
                self._status(
                    ERROR, f"part {node_name(part)}", message, frame=lost.frame, steps=share
                )
            )
        return out

    def _readers(self) -> DiagnosticStatus:
        reading = ", ".join(sorted(self.readers)) or "none"
        if not self.gone:
            return self._status(OK, "readers", f"reading the states: {reading}")
        went = "; ".join(
            f"{name} gone since frame {frame} ({_clock(wall)})"
            for name, (frame, wall) in sorted(self.gone.items())
        )
        return self._status(WARN, "readers", f"{went}; reading: {reading}")


def _clock(wall: float) -> str:
    return time.strftime("%H:%M:%S UTC", time.gmtime(wall))
