"""Run code in a fresh interpreter in which rclpy, rerun, mcap and its_msgs cannot be imported:
the layering rule of the physics core, the histograms and the cache."""

import subprocess
import sys

BLOCKER = """
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in ('rclpy', 'rerun', 'mcap', 'its_msgs'):
            raise ImportError('blocked: ' + name)
sys.meta_path.insert(0, Block())
"""

# The parameters of an experiment as the cache and the Rerun panel hold them.
PARAMETERS = dict(
    membrane_stiffness=1e4,
    membrane_damping=1.0,
    bending_stiffness=1.0,
    bending_damping=0.1,
    bending_model="spring",
    integrator="implicit",
    requested_time_step=0.01,
    adaptive_time_step=True,
    total_mass=2.0,
    gravity=(0.0, 0.0, -9.81),
)


def run_without_ros(code: str) -> None:
    subprocess.run([sys.executable, "-c", BLOCKER + code], check=True)
