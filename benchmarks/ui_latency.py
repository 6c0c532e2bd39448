"""The interaction page's latency and frame rate, in a real browser against `its launch --ui`.

The benchmark sheet with four experiments, dt = 1/60 s in real time, all processes on both
cores as a user runs them, and headless Debian chromium (software rendering: this machine has
no GPU) driven by Playwright. A vertex of the second experiment is grabbed and the pointer
moved 40 times at 30 Hz. The latency of a move to the published frame is the time from the
page sending its drag target to the first state the simulation publishes with it (received by a
ROS probe beside the system; both clocks are this machine's), and to the bridge's target reaching
ROS (the same probe, on the drag target topic); the round trip adds the way back,
to the page receiving the first view that carries it (the analysis node and the bridge in
between). The page's frame rate is the frames it drew with new data per second; the
simulation's is the frames it published per second of wall time, as the ROS probe saw them.
The last row slows the page's CPU four-fold (Chromium's throttling), so that it draws fewer
frames than the simulation publishes: it is shown the newest frame, not a queue of old ones.
"""

from __future__ import annotations

import os
import pathlib
import re
import signal
import statistics
import subprocess
import sys
import threading
import time

from end_to_end import scene_file
from its_analysis_node.ui.options import CHROMIUM, HEADLESS_CHROMIUM_ARGS

ROOT = pathlib.Path(__file__).resolve().parents[1]
STEP = 1.0 / 60.0
MOVES = 40
RATE_WINDOW = 4.0  # [s] the frame rates are counted over at least this long
RATE_FRAMES = 5  # and at least this many simulated frames
SLOWED = 4  # the slow page's CPU slowdown


def _launch(scene: pathlib.Path):
    its = pathlib.Path(sys.executable).with_name("its")
    every_core = f"0-{(os.cpu_count() or 1) - 1}"  # make bench pins itself to one core
    process = subprocess.Popen(
        ["taskset", "-c", every_core, str(its), "launch", str(scene), "--headless", "--ui"]
        + ["--ui-port", "0", "--ui-ws-port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    lines: list[str] = []
    threading.Thread(target=lambda: lines.extend(process.stdout), daemon=True).start()
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        for line in list(lines):
            match = re.search(r"its ui: open (\S+)", line)
            if match:
                return process, match.group(1), lines
        if process.poll() is not None:
            break
        time.sleep(0.1)
    process.kill()
    raise RuntimeError("its launch --ui printed no page URL:\n" + "".join(lines[-40:]))


def measure(
    n: int, experiments: int = 4, screenshot: pathlib.Path | None = None, slowed: float = 1
) -> dict:
    """Latencies [ms], the page's and the simulation's frame rates [1/s] at n x n; `slowed`:
    the page's CPU slowed so many times (Chromium's throttling), a page slower than the
    simulation."""
    from playwright.sync_api import TimeoutError as PageTimeout
    from playwright.sync_api import sync_playwright

    process, url, output = _launch(scene_file(n, time_step=STEP, experiments=experiments))
    try:
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(
                executable_path=CHROMIUM, args=list(HEADLESS_CHROMIUM_ARGS)
            )
            page = browser.new_page(viewport={"width": 1600, "height": 900})
            page.goto(url)
            if slowed > 1:
                cdp = page.context.new_cdp_session(page)
                cdp.send("Emulation.setCPUThrottlingRate", {"rate": slowed})
            page.wait_for_function("window.its && window.its.ready", timeout=120_000)
            name = page.evaluate("its.experiments()[1]")
            # past the start: the page has drawn frames the analysis node sent (a fixed two
            # seconds once measured a page that had drawn none yet: 0 frames/s)
            page.wait_for_function(
                f"its.shownFrame('{name}') >= 0 && its.renderedFrames >= 3", timeout=120_000
            )
            probe = "({drawn: its.renderedFrames, t: performance.now()})"
            published = _Published(name)
            # at least RATE_WINDOW seconds and RATE_FRAMES published frames (at 101 x 101 a
            # frame can take seconds: a fixed window would count none); the simulation's rate
            # from what it published (the page's shown frame can lag at the start)
            deadline = time.monotonic() + 180
            while published.newest() is None:  # the probe's subscription matched, a frame came
                if time.monotonic() > deadline:
                    raise RuntimeError(f"the simulation published no frame of {name} in 180 s")
                time.sleep(0.05)
            before, first = page.evaluate(probe), published.newest()
            while True:
                time.sleep(0.25)
                after, last = page.evaluate(probe), published.newest()
                enough = last[1] - first[1] >= RATE_FRAMES
                if (enough and after["t"] - before["t"] >= 1e3 * RATE_WINDOW) or (
                    time.monotonic() > deadline
                ):
                    break
            seconds = (after["t"] - before["t"]) / 1e3
            if last[0] <= first[0]:
                raise RuntimeError(f"the simulation published no new frame of {name} in 180 s")
            sim_fps = (last[1] - first[1]) / (last[0] - first[0])
            corner = n * n - 1  # the free far corner
            grabbed = False
            for _ in range(20):
                p = page.evaluate(f"its.vertexScreen('{name}', {corner})")
                page.mouse.move(p["x"], p["y"])
                page.mouse.down()
                deadline = time.monotonic() + 3.0
                while time.monotonic() < deadline and not grabbed:
                    grabbed = f"dragging vertex {corner} " in page.evaluate("its.message()")
                    time.sleep(0.02)
                if grabbed:
                    break
                page.mouse.up()
            if not grabbed:
                raise RuntimeError(
                    f"could not grab vertex {corner}: {page.evaluate('its.message()')}"
                )
            for k in range(1, MOVES + 1):
                page.mouse.move(p["x"] + 2 * k, p["y"] - 4 * k)
                time.sleep(1 / 30)
            # the page sends at most one target a frame, so at 101 x 101 (a frame every few
            # seconds) only a few went; the last comes back a frame or two later
            try:
                page.wait_for_function(
                    "its.latency.length > 0 && its.pending() === 0", timeout=120_000
                )
            except PageTimeout:
                state = page.evaluate(
                    "({pending: its.pending(), latencies: its.latency.length, "
                    "sent: its.sent.length, received: its.received, message: its.message()})"
                )
                raise RuntimeError(
                    f"{n} x {n}: a drag target never came back in 120 s: page {state}, "
                    f"published frames of {name}: {published.newest()}; the system printed:\n"
                    + "".join(output[-60:])
                ) from None
            latency = page.evaluate("its.latency.slice()")
            to_frame, to_ros = published.latencies(page.evaluate("its.sent.slice()"))
            if screenshot is not None:
                screenshot.parent.mkdir(parents=True, exist_ok=True)
                page.screenshot(path=str(screenshot))
            page.mouse.up()
            browser.close()
    finally:
        os.killpg(process.pid, signal.SIGINT)
        try:
            process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
    if not latency or not to_frame:
        raise RuntimeError("no drag target came back in a frame")
    latency.sort()
    to_frame.sort()
    return {
        "ros_median": statistics.median(to_ros) if to_ros else float("nan"),
        "moves": len(latency),
        "median": statistics.median(latency),
        "p90": latency[int(0.9 * (len(latency) - 1))],
        "frame_median": statistics.median(to_frame),
        "frame_p90": to_frame[int(0.9 * (len(to_frame) - 1))],
        "page_fps": (after["drawn"] - before["drawn"]) / seconds,
        "sim_fps": sim_fps,
    }


class _Published:
    """A ROS probe on an experiment's state topic, on a thread of its own: when each drag
    target was first published in a frame (this machine's wall clock)."""

    def __init__(self, experiment: str):
        from its_msgs.msg import ExperimentState
        from its_sim_node.ros import topics
        from its_sim_node.ros.client import Client
        from its_sim_node.ros.qos import LIVE

        from geometry_msgs.msg import PointStamped

        self.received: list[tuple[float, tuple, int]] = []  # (wall time [s], target [m], frame)
        self.targets: list[tuple[float, tuple]] = []  # the bridge's, as they reach ROS
        self._client = Client("its_bench_latency", timeout=5.0)
        self._client.node.create_subscription(
            ExperimentState, topics.state(experiment), self._keep, LIVE
        )
        self._client.node.create_subscription(
            PointStamped,
            topics.DRAG_TARGET,
            lambda m: self.targets.append((time.time(), (m.point.x, m.point.y, m.point.z))),
            10,
        )
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _keep(self, msg):
        self.received.append((time.time(), tuple(msg.drag_target), msg.frame))

    def newest(self) -> tuple[float, int] | None:
        """(wall time [s], frame) of the newest state received, or None."""
        return (self.received[-1][0], self.received[-1][2]) if self.received else None

    def _spin(self):
        while not self._stop.is_set():
            self._client.spin_until(lambda: self._stop.is_set(), timeout=0.05)

    def latencies(self, sent: list[dict]) -> tuple[list[float], list[float]]:
        """[ms] from each target sent (the page's {target, wall}) to its first frame, and to
        its reaching ROS from the bridge."""
        time.sleep(0.5)  # the last frames
        self._stop.set()
        self._thread.join(timeout=5)
        self._client.close()
        to_frame, to_ros = [], []
        for s in sent:  # the first with it (as the page matches: to rounding)
            for received, out in ((self.received, to_frame), (self.targets, to_ros)):
                at = next((r[0] for r in received if _near(r[1], s["target"])), None)
                if at is not None:
                    out.append(1e3 * at - s["wall"])
        return to_frame, to_ros


def _near(a, b) -> bool:
    return sum(abs(x - y) for x, y in zip(a, b)) < 1e-9


def _rate(per_second: float) -> str:
    """A frame rate to its tenths, or to two figures below one a second."""
    return f"{per_second:.1f}" if per_second >= 1 else f"{per_second:.2g}"


def section(progress, headline) -> list[str]:
    """The benchmark page's section (and its headlines through `headline(section, text)`)."""
    lines = [
        "## The interaction page",
        "",
        __doc__.split("\n\n", 1)[1].replace("\n", " ").strip(),
        "",
        "| N x N | experiments | simulation [frames/s, 60 is real time] | page [frames/s] | "
        "moves | to ROS (the bridge's target): median [ms] | to the published frame: median "
        "[ms] | 90th percentile | round trip to the page: median [ms] | 90th percentile |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for n, slowed in ((21, 1), (41, 1), (101, 1), (41, SLOWED)):
        slow = "" if slowed == 1 else f" (its CPU slowed {slowed}-fold)"
        progress(f"bench: the interaction page at {n} x {n}{slow}")
        shot = ROOT / "docs" / "images" / "ui.png" if (n, slowed) == (41, 1) else None
        r = measure(n, screenshot=shot, slowed=slowed)
        lines.append(
            f"| {n} x {n} | 4 | {_rate(r['sim_fps'])} | {_rate(r['page_fps'])}{slow} | "
            f"{r['moves']} | "
            f"{r['ros_median']:.0f} | {r['frame_median']:.0f} | {r['frame_p90']:.0f} | "
            f"{r['median']:.0f} | {r['p90']:.0f} |"
        )
        headline(
            "interaction page",
            f"- {n} x {n}, four experiments, dt = 1/60 s: the simulation at "
            f"{_rate(r['sim_fps'])} frames/s (60: real time), the page drawing "
            f"{_rate(r['page_fps'])}{slow}; pointer to the "
            f"published frame {r['frame_median']:.0f} ms median ({r['frame_p90']:.0f} at the "
            f"90th percentile), round trip to the page {r['median']:.0f} ms "
            f"({r['p90']:.0f})",
        )
    return lines + ["", "![the interaction page, 41 x 41](../images/ui.png)", ""]


if __name__ == "__main__":
    # the section alone, written into the performance page and the README's headlines; with
    # sizes, each size's figures printed only
    if sys.argv[1:]:
        for size in [int(a) for a in sys.argv[1:]]:
            print(size, measure(size))
    else:
        from its_sim_node.validation import figures as readme
        from common import progress, write_alone

        section_lines = section(progress, readme.headline)
        write_alone("## The interaction page", section_lines, "ui_latency.py")
        print("\n".join(section_lines))
