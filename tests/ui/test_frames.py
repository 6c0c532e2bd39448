"""The frames a page pulls from the bridge: only the newest of each topic, only what is newer
than the page has, a wait for one when there is none, and a reply laid out as the page reads it."""

import struct
import threading

from its_analysis_node.ui import frames


def test_a_page_gets_the_newest_message_of_each_topic_changed_since_its_last_reply():
    store = frames.FrameStore()
    store.put("/a/view", b"a1")
    store.put("/b/view", b"b1")
    store.put("/a/view", b"a2")  # the page had not asked: a1 is never sent
    sequence, messages = store.newer(0, timeout=0)
    assert (sequence, dict(messages)) == (3, {"/b/view": b"b1", "/a/view": b"a2"})
    store.put("/b/view", b"b2")
    sequence, messages = store.newer(sequence, timeout=0)
    assert (sequence, messages) == (4, [("/b/view", b"b2")])  # /a/view has not changed since


def test_a_request_waits_for_the_next_message_or_comes_back_empty():
    store = frames.FrameStore()
    store.put("/a/view", b"a1")
    assert store.newer(1, timeout=0.01) == (1, [])  # nothing new: empty after the wait
    replies = []
    waiting = threading.Thread(target=lambda: replies.append(store.newer(1, timeout=60)))
    waiting.start()
    store.put("/a/view", b"a2")
    waiting.join(timeout=60)
    assert replies == [(2, [("/a/view", b"a2")])]


def test_a_page_pulls_the_topics_it_asks_for_and_a_late_subscriber_gets_every_newest():
    store = frames.FrameStore()
    store.put("/its/topology", b"t1")
    store.put("/its/experiments/a/view", b"a1")
    assert store.newer(0, timeout=0, under="/its/experiments/") == (
        2,
        [("/its/experiments/a/view", b"a1")],
    )
    assert store.newest("/its/topology") == b"t1"
    assert store.newest("/its/colliders") is None


def test_a_sequence_the_store_has_not_reached_asks_for_everything():
    store = frames.FrameStore()  # a bridge that restarted, asked by a page that knew the old one
    store.put("/a/view", b"a1")
    assert store.newer(50, timeout=0) == (1, [("/a/view", b"a1")])


def test_a_reply_is_laid_out_for_the_page_every_message_on_an_eight_byte_boundary():
    messages = [("/a/view", b"x" * 13), ("/a/histogram", b""), ("/b/view", bytes(range(8)))]
    reply = frames.pack(7, messages)
    (length,) = struct.unpack_from("<I", reply)
    assert (4 + length) % frames.ALIGN == 0
    assert frames.unpack(reply) == (7, messages)
    # the first message right after the header, the second (empty) and third after its padding
    assert reply[4 + length : 4 + length + 13] == b"x" * 13
    assert reply[4 + length + 16 : 4 + length + 24] == bytes(range(8))
    assert len(reply) == 4 + length + 16 + 8
    assert frames.unpack(frames.pack(0, [])) == (0, [])
