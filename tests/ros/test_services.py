"""keep_replies: a reply the middleware could not deliver (the client's reply reader not yet
discovered) is sent again until it goes, exactly once, and a node's services are all covered."""

import warnings

import rclpy
from rclpy.node import Node
from std_srvs.srv import Trigger

from its_sim_node.ros import services


class FakeService:
    """Warns as rclpy does on a Fast DDS send timeout for the first `lost` sends."""

    def __init__(self, lost: int):
        self.srv_name, self.lost, self.sent, self.attempts = "/its/fake", lost, [], 0

    def send_response(self, response, header):
        self.attempts += 1
        if self.attempts <= self.lost:
            warnings.warn(
                "failed to send response (timeout): unmatched", RuntimeWarning, stacklevel=1
            )
            return
        self.sent.append((response, header))


class FakeLogger:
    def __init__(self):
        self.lines = []

    def warning(self, text):
        self.lines.append(text)


class FakeNode:
    def __init__(self, *fakes):
        self.services, self.logger = list(fakes), FakeLogger()

    def get_logger(self):
        return self.logger


def test_a_reply_is_sent_again_until_the_reader_is_discovered():
    fake = FakeService(lost=3)
    node = FakeNode(fake)
    services.keep_replies(node)
    services.keep_replies(node)  # again: no second wrapper
    fake.send_response("response", "header")
    assert fake.attempts == 4
    assert fake.sent == [("response", "header")]
    assert node.logger.lines == []


def test_a_reply_that_never_goes_is_given_up_with_a_warning():
    fake = FakeService(lost=10**6)
    node = FakeNode(fake)
    services.keep_replies(node)
    fake.send_response("response", "header")
    assert fake.attempts == services.ATTEMPTS and fake.sent == []
    assert "/its/fake" in node.logger.lines[0] and "lost" in node.logger.lines[0]


def test_other_warnings_are_not_mistaken_for_a_lost_reply():
    fake = FakeService(lost=0)
    services.keep_replies(FakeNode(fake))
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        fake.send_response("r", "h")
    assert fake.attempts == 1


def test_every_service_of_a_real_node_is_covered():
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = Node("its_test_services", context=context)
        node.create_service(Trigger, "/its/test/trigger", lambda request, response: response)
        services.keep_replies(node)
        names = {s.srv_name: getattr(s, "_its_keeps_replies", False) for s in node.services}
        assert names["/its/test/trigger"]
        assert any(name.endswith("/set_parameters") for name in names)
        assert all(names.values())
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
