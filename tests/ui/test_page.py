"""The interaction page in a real browser (Debian's chromium, driven by Playwright) against a
launched system: pull a vertex of the second experiment with the mouse and see every experiment
follow, release, pin while paused, a refused parameter, cache navigation, and a browser that
sends bad input."""

import os
import re
import signal
import subprocess
import sys
import textwrap
import threading

import numpy as np
import pytest
from std_srvs.srv import Trigger

from its_analysis_node.ui.options import CHROMIUM, HEADLESS_CHROMIUM_ARGS
from its_sim_node.ros.client import Client
from its_sim_node.ros.messages import vertices
from waiting import SYSTEM_DEADLINE, quiet_for, until

ITS = os.path.join(os.path.dirname(sys.executable), "its")
EXPERIMENTS = ["soft", "medium", "stiff"]
CORNER = 48  # the free far corner of the 7 x 7 sheet
CENTER = 24
SCENE = textwrap.dedent("""\
    name: page_scene
    mesh: {generator: sheet, width: 1.0, height: 1.0, columns: 7, translate: [0, 0, 1.0]}
    globals: {time_step: 0.01, total_mass: 0.5, drag_stiffness: 40.0}
    experiments:
      - {name: soft, membrane_stiffness: 2000.0, membrane_damping: 2.0, bending_stiffness: 0.01}
      - {name: medium, membrane_stiffness: 4000.0, membrane_damping: 2.0, bending_stiffness: 0.05}
      - {name: stiff, membrane_stiffness: 8000.0, membrane_damping: 2.0, bending_stiffness: 0.2}
    pins: [{vertex: 0}, {vertex: 6}]
    display: {spacing: [1.5, 0.0, 0.0]}
    """)


class Launched:
    """A command that starts the page (`its launch SCENE --ui`, `its ui`) with its output
    collected, and the page's URL from it."""

    def __init__(self, argv: list[str]):
        self.process = subprocess.Popen(
            argv,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,
        )
        self.lines: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.process.stdout:
            self.lines.append(line)

    def url(self, timeout: float = 60.0) -> str:
        def printed():
            for line in list(self.lines):
                match = re.search(r"its ui: open (\S+)", line)
                if match:
                    return match.group(1)
            assert self.process.poll() is None, "".join(self.lines)
            return None

        return until(printed, lambda: "the page URL:\n" + "".join(self.lines), timeout=timeout)

    def stop(self) -> int:
        if self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGINT)
        return self.process.wait(timeout=30)


@pytest.fixture(scope="module")
def system(tmp_path_factory):
    if not os.path.exists(CHROMIUM):
        pytest.fail(f"{CHROMIUM} is missing: `make test` installs Debian's chromium package")
    scene = tmp_path_factory.mktemp("page") / "page_scene.yaml"
    scene.write_text(SCENE)
    ui = ["--headless", "--ui", "--ui-port", "0", "--ui-ws-port", "0"]
    launched = Launched([ITS, "launch", str(scene), *ui])
    client = Client("its_test_page", timeout=SYSTEM_DEADLINE)
    try:
        yield launched, client
    finally:
        client.close()
        code = launched.stop()
        assert code == 0, "".join(launched.lines)


@pytest.fixture(scope="module")
def page(system):
    from playwright.sync_api import sync_playwright

    launched, _ = system
    url = launched.url()
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(
            executable_path=CHROMIUM, args=list(HEADLESS_CHROMIUM_ARGS)
        )
        page = browser.new_page(viewport={"width": 1400, "height": 800})
        errors = []
        page.on("pageerror", lambda error: errors.append(str(error)))
        page.goto(url)
        page.wait_for_function("window.its && window.its.ready", timeout=30_000)
        yield page
        browser.close()
        assert not errors, errors


@pytest.fixture
def running(system, page):
    """Each test starts from the initial conditions, running, nothing held."""
    _, client = system
    from its_msgs.srv import Drag

    client.call(Drag, "/its/drag", Drag.Request(grab=False), check=False)
    client.call(Trigger, "/its/reset")
    client.call(Trigger, "/its/play")
    page.wait_for_function("!its.paused()", timeout=10_000)
    return client


def _states(client, after: int = -1):
    return client.latest_states(EXPERIMENTS, after_frame=after)


def _shows(page, text: str, timeout: float) -> bool:
    """Whether the page's message line shows `text` within `timeout` seconds."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    try:
        page.wait_for_function(
            "text => its.message().includes(text)", arg=text, timeout=timeout * 1000
        )
    except PlaywrightTimeout:
        return False
    return True


def _screen(page, experiment: str, vertex: int) -> tuple[float, float]:
    p = page.evaluate(f"its.vertexScreen('{experiment}', {vertex})")
    return p["x"], p["y"]


def _press(page, experiment: str, vertex: int) -> tuple[float, float]:
    """Press the mouse on a vertex's control point until the page says it grabbed it (the
    sheet swings, so the point can move away between finding it and pressing)."""
    for _ in range(10):
        x, y = _screen(page, experiment, vertex)
        page.mouse.move(x, y)
        page.mouse.down()
        if _shows(page, f"dragging vertex {vertex} ", timeout=2.0):
            return x, y
        page.mouse.up()
    raise AssertionError(f"could not grab vertex {vertex}: {page.evaluate('its.message()')}")


def test_pulling_a_vertex_of_the_second_experiment_pulls_every_experiment(page, running):
    client = running
    x, y = _press(page, EXPERIMENTS[1], CORNER)
    start = {n: vertices(s.positions)[CORNER] for n, s in _states(client).items()}
    page.mouse.move(x, y - 180, steps=30)  # upward on the screen, in 30 moves
    frame = max(s.frame for s in _states(client).values())
    held = _states(client, after=frame + 60)  # held there for 60 frames
    for name, state in held.items():
        assert state.drag_vertex == CORNER, name
        target = np.array(state.drag_target)
        now = vertices(state.positions)[CORNER]
        # the target is up, and the vertex went toward it
        assert target[2] > start[name][2] + 0.1, name
        assert np.linalg.norm(now - target) < np.linalg.norm(start[name] - target) - 0.05, name
    page.mouse.up()
    until(lambda: all(s.drag_vertex == -1 for s in _states(client).values()), "release")
    # the page shows the release's reply, which may come a moment after the frame showing it
    assert _shows(page, "released vertex 48", timeout=10), page.evaluate("its.message()")


def _in_sight(page, experiment: str, vertex: int) -> bool:
    x, y = _screen(page, experiment, vertex)
    return page.evaluate(f"its.pickAt({x}, {y})") == {"experiment": experiment, "vertex": vertex}


def _visible(page, experiment: str, candidates) -> int:
    """A vertex whose control point is the nearest one at its own place on the screen (on the
    hanging sheet one can stand in front of another)."""
    seen = {}
    for vertex in candidates:
        x, y = _screen(page, experiment, vertex)
        seen[vertex] = page.evaluate(f"its.pickAt({x}, {y})")
        if seen[vertex] == {"experiment": experiment, "vertex": vertex}:
            return vertex
    raise AssertionError(f"none of {candidates} is in sight in {experiment}: {seen}")


def _click(page, experiment: str, vertex: int, reply: str):
    """Click a vertex's control point until the page shows the reply (a click that misses,
    the frame still settling after the pause, does nothing)."""
    for _ in range(5):
        x, y = _screen(page, experiment, vertex)
        page.mouse.click(x, y)
        if _shows(page, reply, timeout=5.0):
            return
    raise AssertionError(f"no {reply!r}: {page.evaluate('its.message()')}")


def test_clicking_a_vertex_while_paused_pins_it_in_every_experiment(page, running):
    client = running
    _states(client, after=150)  # hanging from its pins, seen from the front, not edge on
    page.click("#pause")
    page.wait_for_function("its.paused()", timeout=10_000)
    vertex = _visible(page, EXPERIMENTS[2], [CENTER, 23, 25, 17, 31, 16, 18, 30, 32, 38])
    _click(page, EXPERIMENTS[2], vertex, f"vertex {vertex} pinned (xyz removed)")
    pinned = _states(client)
    assert all(vertex in list(s.constrained_vertices) for s in pinned.values())
    page.click("#play")
    before = {n: vertices(s.positions)[vertex] for n, s in pinned.items()}
    frame = max(s.frame for s in pinned.values())
    later = _states(client, after=frame + 20)
    for name, state in later.items():
        np.testing.assert_allclose(vertices(state.positions)[vertex], before[name], atol=1e-6)
    page.click("#pause")
    page.wait_for_function("its.paused()", timeout=10_000)
    # clicked again, in any experiment where it is in sight: unpinned in all
    shown = next(e for e in EXPERIMENTS if _in_sight(page, e, vertex))
    _click(page, shown, vertex, f"vertex {vertex} unpinned")


def test_a_value_the_node_refuses_shows_its_reason_and_changes_nothing(page, running):
    client = running
    field = page.locator('.parameter[data-name="time_step"] input')
    field.fill("5")
    field.dispatch_event("change")
    until(lambda: "time_step not set" in page.evaluate("its.message()"), "the refusal")
    message = page.evaluate("its.message()")
    assert "out of range" in message and "Max: 1.0" in message
    assert page.locator('.parameter[data-name="time_step"].refused').count() == 1
    assert client.get_parameters(["time_step"]) == {"time_step": 0.01}
    assert field.input_value() == "0.01"  # the field shows the node's value again
    field.fill("0.02")
    field.dispatch_event("change")
    until(lambda: client.get_parameters(["time_step"])["time_step"] == 0.02, "the change")
    field.fill("0.01")  # typed before the reply to 0.02 is back, perhaps: it must not undo this
    field.dispatch_event("change")
    until(lambda: client.get_parameters(["time_step"])["time_step"] == 0.01, "the change")


def _navigate(page, button: str) -> int:
    """Click a cache button; the frame its reply names (the status line shows it)."""
    page.evaluate("document.getElementById('cache-status').textContent = ''")
    page.click(button)
    until(lambda: "frames cached" in page.locator("#cache-status").text_content(), "reply")
    return int(re.search(r"frame (\d+)", page.locator("#cache-status").text_content()).group(1))


def test_the_cache_navigation_shows_the_cached_frame(page, running):
    _states(running, after=30)  # some frames in the cache
    page.click("#pause")  # a still ring: while running, the oldest frames are overwritten
    page.wait_for_function("its.paused()", timeout=10_000)
    name = EXPERIMENTS[0]
    first = _navigate(page, "#c-first")
    page.wait_for_function(f"its.shownFrame('{name}') === {first}", timeout=10_000)
    later = _navigate(page, "#c-next")
    page.wait_for_function(f"its.shownFrame('{name}') === {later}", timeout=10_000)
    # while navigating, the live frames do not replace the cached one
    quiet_for(0.3, lambda: page.evaluate(f"its.shownFrame('{name}')") != later, "a live frame")
    paused_at = max(s.frame for s in _states(running).values())
    page.click("#c-live")
    page.wait_for_function(f"its.shownFrame('{name}') === {paused_at}", timeout=10_000)
    page.click("#play")
    page.wait_for_function(f"its.shownFrame('{name}') > {paused_at}", timeout=10_000)


def test_the_page_draws_only_when_something_changed(page, running):
    """Software rendering shares the cores with the simulation: a still scene is not drawn
    again and again; a camera move is drawn at once."""
    page.click("#pause")
    page.wait_for_function("its.paused()", timeout=10_000)
    paused_at = max(s.frame for s in _states(running).values())
    for name in EXPERIMENTS:  # the last frames in flight are drawn
        page.wait_for_function(f"its.shownFrame('{name}') === {paused_at}", timeout=10_000)
    before = page.evaluate("its.draws")
    # ~60 animation frames: the analysis node repeats the view twice a second
    quiet_for(1.0, lambda: page.evaluate("its.draws") - before > 4, "more than 4 draws")
    box = page.locator("canvas").bounding_box()
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    drawn = page.evaluate("its.draws")
    page.mouse.wheel(0, -120)  # zoom in
    page.wait_for_function(f"its.draws > {drawn}", timeout=5_000)
    page.click("#play")


def test_a_page_that_draws_slower_than_frames_come_is_shown_the_newest(page, running, system):
    """A page that cannot keep up (its CPU slowed 8-fold here) skips frames rather than
    queueing them: when the simulation pauses, the page shows the paused frame within a few
    frames it draws, not after drawing seconds of older frames first."""
    client = running
    launched, _ = system
    slow = page.context.browser.new_page(viewport={"width": 1400, "height": 800})
    try:
        slow.goto(launched.url())
        slow.wait_for_function("window.its && window.its.ready", timeout=60_000)
        # slowed once loaded (loading at an eighth of the speed only costs the suite time)
        slow.context.new_cdp_session(slow).send("Emulation.setCPUThrottlingRate", {"rate": 8})
        # long enough running that a page sent every frame would be far behind by now
        slow.wait_for_function("its.renderedFrames > 10", timeout=120_000)
        client.call(Trigger, "/its/pause")
        drawn = slow.evaluate("its.renderedFrames")
        frame = _states(client)[EXPERIMENTS[0]].frame  # the frame it paused at
        slow.wait_for_function(f"its.shownFrame('{EXPERIMENTS[0]}') === {frame}", timeout=120_000)
        # the frame in flight, the paused one and the analysis node's repeats of it
        assert slow.evaluate("its.renderedFrames") - drawn <= 8
    finally:
        slow.close()


def test_bad_input_from_a_browser_is_refused_and_the_simulation_runs_on(page, running, system):
    client = running
    launched, _ = system

    def call(name, request):
        return page.evaluate(f"its.call({name!r}, {request})")

    reply = call("/its/pin", "{vertex: 4294967296, dof_mask: 7, pin: true}")
    assert reply == {
        "success": False,
        "message": "vertex = 4294967296; must be an integer in 0..4294967295",
    }
    reply = call("/its/drag", "{grab: true, vertex: 100000, target: {x: 0, y: 0, z: 1}}")
    assert reply["success"] is False and "vertex 100000 does not exist" in reply["message"]
    reply = call("/its/drag", "{grab: true, vertex: 3, target: {x: NaN, y: 0, z: 1}}")
    assert "target.x = None; must be a number" in reply["message"]  # JSON carries NaN as null
    reply = call("/its/pin", "{vertex: 3, sideways: 1}")
    assert "sideways: unknown field" in reply["message"]
    reply = call("/its/ui/frames", "{after: 'newest'}")
    assert "needs {after: SEQUENCE}, an integer" in reply["failure"]
    reply = call("/its/ui/set_parameter", "{name: 'time_step', value: 'fast'}")
    assert reply["success"] is False and "must be a number" in reply["message"]
    # malformed, non-finite and flooding drag targets
    page.evaluate("its.publishRaw('/its/drag_target', '{not json')")
    page.evaluate(
        "its.publishRaw('/its/drag_target', JSON.stringify({header: {frame_id: 'soft'}, "
        "point: {x: NaN, y: 0, z: 0}}))"
    )
    frame = max(s.frame for s in _states(client).values())
    page.evaluate(
        "for (let k = 0; k < 2000; k++) its.publishRaw('/its/drag_target', JSON.stringify("
        "{header: {frame_id: 'soft'}, point: {x: k, y: 0, z: 0}}))"
    )
    later = _states(client, after=frame + 30)  # the simulation keeps stepping
    assert all(s.drag_vertex == -1 for s in later.values())  # nothing was grabbed
    assert launched.process.poll() is None
    assert "drag target" in "".join(launched.lines)  # the bridge said why it ignored them
