"""Service replies that are not lost to discovery.

A server can answer a new client only once it has discovered the client's reply reader. Fast
DDS waits 100 ms for that in rmw_send_response and otherwise drops the reply (rclpy warns
"failed to send response (timeout)"; ros2/rmw_fastrtps#842), so on a busy machine a client's
first request can go unanswered although the client saw the service ready. `keep_replies`
makes a node send such a reply again until the reader is discovered: every request is
answered exactly once, without the client having to repeat requests that are not idempotent
(a step, the next cached frame).
"""

from __future__ import annotations

import warnings

ATTEMPTS = 50  # each waits up to 100 ms in the middleware: about 5 s for discovery in all
_TIMEOUT = "failed to send response (timeout)"


def keep_replies(node) -> None:
    """Make every service of `node`, its own and rclpy's parameter services, send a reply
    again while the middleware reports the client's reply reader undiscovered. Call after the
    node's services are created; calling again covers services created since."""
    for service in node.services:
        if getattr(service, "_its_keeps_replies", False):
            continue
        service.send_response = _persistent(service.send_response, service.srv_name, node)
        service._its_keeps_replies = True


def _persistent(send, name: str, node):
    def send_response(response, header) -> None:
        for _ in range(ATTEMPTS):
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", RuntimeWarning)
                send(response, header)
            if not any(_TIMEOUT in str(w.message) for w in caught):
                return
        node.get_logger().warning(
            f"{name}: the client's reply reader was not discovered within {ATTEMPTS} attempts "
            "of 100 ms; its reply is lost"
        )

    return send_response
