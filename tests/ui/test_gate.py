"""The interaction bridge open to a network only with its token (ui/gate.py): `its ui --host
0.0.0.0` refuses the page and the WebSocket to whoever lacks the token its URL carries, logs
each refused connection, and lets the page that has it connect."""

import os
import re
import socket
import sys
import urllib.error
import urllib.request

import pytest

from its_analysis_node.ui.options import CHROMIUM, HEADLESS_CHROMIUM_ARGS
from test_page import Launched
from waiting import until

ITS = os.path.join(os.path.dirname(sys.executable), "its")
TOKEN = "a-token-given-on-the-command-line"


@pytest.fixture(scope="module")
def bridge():
    launched = Launched(
        [ITS, "ui", "--host", "0.0.0.0", "--port", "0", "--ws-port", "0", "--token", TOKEN]
    )
    try:
        yield launched.url(), launched.lines
    finally:
        assert launched.stop() == 0, "".join(launched.lines)


def _ports(url: str) -> tuple[int, int]:
    page = int(re.search(r"http://[^:/]+:(\d+)/", url).group(1))
    ws = int(re.search(r"ws=ws://[^:/]+:(\d+)", url).group(1))
    return page, ws


def _get(port: int, path: str, cookie: str | None = None) -> int:
    """The reply's status; a refused one must not hand out the token (as a cookie)."""
    request = urllib.request.Request(f"http://127.0.0.1:{port}{path}")
    if cookie:
        request.add_header("Cookie", cookie)
    try:
        with urllib.request.urlopen(request, timeout=10) as reply:
            return reply.status
    except urllib.error.HTTPError as error:
        assert TOKEN not in str(error.headers), error.headers
        return error.code


def _upgrade(port: int, path: str) -> str:
    """The status line the WebSocket port answers an upgrade request for `path` with."""
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        s.sendall(
            f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nConnection: Upgrade\r\n"
            "Upgrade: websocket\r\nSec-WebSocket-Version: 13\r\n"
            "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
            "Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n".encode()
        )
        return s.recv(4096).split(b"\r\n", 1)[0].decode()


def test_the_page_and_the_websocket_need_the_token(bridge):
    url, lines = bridge
    assert f"token={TOKEN}" in url
    page, ws = _ports(url)
    assert _get(page, "/") == 403
    assert _get(page, "/?token=wrong") == 403
    assert _get(page, f"/?token={TOKEN}") == 200
    assert _get(page, "/dist/its.js", cookie=f"its_token={TOKEN}") == 200  # the page's own loads
    assert _upgrade(ws, "/") == "HTTP/1.1 403 Forbidden"
    assert _upgrade(ws, "/?token=wrong") == "HTTP/1.1 403 Forbidden"
    assert _upgrade(ws, f"/?token={TOKEN}") == "HTTP/1.1 101 Switching Protocols"
    refused = lambda: sum("refused a WebSocket connection from 127.0.0.1" in x for x in lines)  # noqa: E731
    until(lambda: refused() >= 2, lambda: "".join(lines), timeout=10)


def test_the_page_with_the_token_connects(bridge):
    from playwright.sync_api import sync_playwright

    url, _ = bridge
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(
            executable_path=CHROMIUM, args=list(HEADLESS_CHROMIUM_ARGS)
        )
        page = browser.new_page()
        page.goto(url.replace("localhost", "127.0.0.1"))
        page.wait_for_function("window.its && its.connections() >= 1", timeout=30_000)
        assert page.evaluate("its.disconnects") == 0
        browser.close()
