"""The page and its WebSocket open to a network only with a key (as Jupyter does it).

Listening on loopback (127.0.0.1, ::1, localhost), nothing changes: whoever can reach the port is
on this machine. Listening on any other address, the bridge makes a token at start (or takes
`--token`) and prints it in the page's URL. The page's HTTP server answers only a request that
carries it (`?token=`, or the cookie it sets on the first such request); the Foxglove WebSocket
server itself listens on loopback, and `Gate` listens on the public address in its place: it
reads each connection's HTTP upgrade request, lets through only one whose path carries the
token (the page adds it), and refuses the others with 403 and a log line naming their address.
The Foxglove SDK has no hook at connection time, hence a gate in front of it. It costs a hop:
0.1-0.2 ms a round trip on an idle machine, more on a busy one (each hop waits for a core).
"""

from __future__ import annotations

import hmac
import http.cookies
import secrets
import socket
import socketserver
import threading
import urllib.parse

LOOPBACK = {"127.0.0.1", "::1", "localhost"}
COOKIE = "its_token"
HEAD_LIMIT = 16 * 1024  # [bytes] an upgrade request's head, at most


def needs_token(host: str) -> bool:
    return host not in LOOPBACK


def make_token(given: str | None) -> str:
    return given or secrets.token_urlsafe(18)


def carries(token: str, path: str, cookie_header: str | None = None) -> bool:
    """Whether a request's path (its query) or cookie carries the token."""
    query = urllib.parse.parse_qs(urllib.parse.urlsplit(path).query)
    offered = query.get("token", [""])[0]
    if not offered and cookie_header:
        jar = http.cookies.SimpleCookie()
        try:
            jar.load(cookie_header)
        except http.cookies.CookieError:
            return False
        offered = jar[COOKIE].value if COOKIE in jar else ""
    return bool(offered) and hmac.compare_digest(offered.encode(), token.encode())


class Gate(socketserver.ThreadingTCPServer):
    """Listens on (host, port) for WebSocket connections and hands those that carry the token
    on to the server at 127.0.0.1:inner_port, byte for byte; `refused(address)` is called for
    the others."""

    daemon_threads = True
    allow_reuse_address = True

    def __init__(self, host: str, port: int, inner_port: int, token: str, refused):
        self.inner_port, self.token, self.refused = inner_port, token, refused
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        self.address_family = family
        super().__init__((host, port), _Pass)
        threading.Thread(target=self.serve_forever, daemon=True, name="its-ui-gate").start()

    @property
    def port(self) -> int:
        return self.server_address[1]


class _Pass(socketserver.BaseRequestHandler):
    def handle(self):
        client, gate = self.request, self.server
        head = b""
        while b"\r\n\r\n" not in head and len(head) < HEAD_LIMIT:
            chunk = client.recv(4096)
            if not chunk:
                return
            head += chunk
        line = head.split(b"\r\n", 1)[0].decode("latin-1")
        parts = line.split(" ")
        path = parts[1] if len(parts) == 3 else ""
        if not carries(gate.token, path):
            client.sendall(
                b"HTTP/1.1 403 Forbidden\r\nContent-Type: text/plain\r\nConnection: close\r\n"
                b"Content-Length: 38\r\n\r\nthe ITS bridge needs the page's token\n"
            )
            gate.refused(self.client_address[0])
            return
        with socket.create_connection(("127.0.0.1", gate.inner_port)) as inner:
            for end in (client, inner):  # small messages each way, at once (no Nagle wait)
                end.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            inner.sendall(head)
            back = threading.Thread(target=_copy, args=(inner, client), daemon=True)
            back.start()
            _copy(client, inner)
            back.join()


def _copy(source: socket.socket, target: socket.socket) -> None:
    """Bytes from source to target until source closes; then target's sending side closes."""
    try:
        while chunk := source.recv(65536):
            target.sendall(chunk)
    except OSError:
        pass  # the other side went: its copy ends too
    finally:
        try:
            target.shutdown(socket.SHUT_WR)
        except OSError:
            pass
