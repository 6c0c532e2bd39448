"""A session's steps beside its frame history take no fresh pages once warm (memory.py): run
in a process of its own, since the allocator's thresholds are the process's."""

import subprocess
import sys

CODE = """
import resource, sys
from its_sim_node.scene.options import RunOptions
from its_sim_node.scene.session import Session
from its_sim_node.scene.spec import parse_scene

scene = {
    "name": "memory",
    "mesh": {"generator": "sheet", "width": 1.0, "height": 1.0, "columns": 61, "rows": 61},
    "globals": {"time_step": 1 / 60, "total_mass": 1.0, "integrator": "implicit"},
    "experiments": [{"name": "a", "membrane_stiffness": 6700.0, "bending_stiffness": 1e-4,
                     "bending_model": "discrete_shells"}],
    "pins": [{"vertex": 0}, {"vertex": 60}],
}
session = Session(parse_scene(scene), RunOptions(history_frames=10), paused=False)
for _ in range(15):  # the history full, every kernel loaded
    session.advance()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(10):
    session.advance()
print((resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / 10)
"""


def test_steps_beside_a_history_take_no_fresh_pages():
    """Before, glibc gave the heap's top back after every step and took it again: 2,400 page
    faults a frame at 61 x 61 (a step's arrays are a few MB; a page is 4 kB)."""
    done = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    faults_per_frame = float(done.stdout.split()[-1])
    assert faults_per_frame < 50, f"{faults_per_frame:.0f} page faults a frame"
