"""Where the interaction page listens: the options of `its ui`, and of `its launch --ui` with
the prefix `ui-` (written once for both)."""

from __future__ import annotations

DEFAULT_PORT = 8080  # the page's HTTP port
DEFAULT_WS_PORT = 8765  # the Foxglove WebSocket port (Foxglove's own default)


def add_ui_arguments(parser, *, prefix: str = "") -> None:
    parser.add_argument(
        f"--{prefix}host",
        default="127.0.0.1",
        help="address the page and its WebSocket listen on (default 127.0.0.1: this machine "
        "only; 0.0.0.0: every network the machine is on: then only with the token the page's "
        "URL carries)",
    )
    parser.add_argument(
        f"--{prefix}token",
        help="the key a page and a WebSocket client must carry when the address is not "
        "loopback (default: one made at start, printed in the page's URL)",
    )
    parser.add_argument(
        f"--{prefix}port",
        type=int,
        default=DEFAULT_PORT,
        help=f"the page's HTTP port (default {DEFAULT_PORT}; 0: any free one)",
    )
    parser.add_argument(
        f"--{prefix}ws-port",
        type=int,
        default=DEFAULT_WS_PORT,
        help=f"the Foxglove WebSocket port (default {DEFAULT_WS_PORT}; 0: any free one)",
    )


# The page in a headless Chromium on a machine without a GPU (the tests' and the benchmarks'):
# Debian's chromium, software WebGL2 (SwiftShader), nothing fetched beside the page.
CHROMIUM = "/usr/bin/chromium"
HEADLESS_CHROMIUM_ARGS = (
    "--no-sandbox",  # run as root
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
)
