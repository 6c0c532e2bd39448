"""The kernel warm-up of the set-up (physics/warmup.py) compiles every kernel a session steps
with, for the argument types it steps them with: afterwards the first frames of every shipped
scene compile nothing (or each process that steps a scene first would compile, for tens of
seconds, inside its first frame)."""

from numba.core import event

from its_sim_node.physics import warmup
from its_sim_node.scene.session import Session
from its_sim_node.scene.spec import SCENES_DIR


class _Compiled(event.Listener):
    def __init__(self):
        self.kernels = []

    def on_start(self, ev):
        pass

    def on_end(self, ev):
        self.kernels.append(ev.data["dispatcher"].py_func.__qualname__)


def test_after_the_warm_up_the_shipped_scenes_compile_nothing():
    warmup.compile_all()
    compiled = _Compiled()
    with event.install_listener("numba:compile", compiled):
        for scene in sorted(SCENES_DIR.glob("*.yaml")):
            session = Session.of(scene)
            for _ in range(2):
                session.advance()
            session.pin(0, 7)
            session.drag(1, (0.0, 0.0, 2.0))
            session.advance()
            session.sim.forces(0)
    assert not compiled.kernels, f"compiled after the warm-up: {sorted(set(compiled.kernels))}"
