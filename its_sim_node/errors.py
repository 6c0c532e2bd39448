"""The errors ITS reports: one root, one subclass per kind of bad input or failure.

Every message names what was wrong and what is allowed, so a caller (the node, the command
line, a test) can show it as it is, in one line:
    ParameterError: time_step = -1 s; must be > 0 and <= 1
Catch `ITSError` to handle any of them; nothing ITS raises for user input is a bare ValueError.
"""

from __future__ import annotations


class ITSError(Exception):
    """Anything ITS refuses or cannot do; the message is meant for the user as it is."""


class ParameterError(ITSError):
    """A parameter value out of its allowed range or of the wrong type, or an unknown name."""


class ControlError(ITSError):
    """A pin, drag, restore or experiment request that names something that does not exist."""


class MeshError(ITSError):
    """A mesh file or generated mesh that cannot be simulated; names the line or the face."""


class SceneError(ITSError):
    """A scene file that cannot be loaded; names the file, the key and what is allowed."""


class RecordingError(ITSError):
    """A recording that cannot be read or written; names the file and the fix."""


class UsageError(ITSError):
    """A command line that cannot be carried out: an option out of its range, a missing file."""


class SolverError(ITSError):
    """A solver that did not reach what was asked of it (a static equilibrium, say)."""
