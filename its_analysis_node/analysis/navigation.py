"""Moving through the frame cache (thesis 3.3.2, 4.3.3): which frame is shown, plain Python.

Live, the newest frame is shown as it arrives. A navigation command (first, last, next,
previous, a percentage of the way from the oldest to the newest) shows a cached frame and
stays there while new frames fill the ring; play steps forward through the cache at the
simulation's frame rate, pause stops there, live follows the simulation again.
"""

from __future__ import annotations

from its_sim_node.errors import ControlError

from .cache import FrameCache

COMMANDS = ("first", "last", "next", "previous", "percent", "play", "pause", "live")


class Navigator:
    """viewing: the cache position shown (0 the oldest), None while live; playing: stepping
    through the cache."""

    def __init__(self, cache: FrameCache):
        self.cache = cache
        self.viewing: int | None = None
        self.playing = False
        self._last_play = None  # when playback last moved [s, the caller's clock]

    @property
    def live(self) -> bool:
        return self.viewing is None

    def position(self) -> int:
        """The cache position shown (the newest while live); the cache must not be empty."""
        return self.cache.count - 1 if self.viewing is None else self.viewing

    def command(self, command: str, percent: float = 0.0, *, now: float = 0.0) -> str:
        """Carry out one of COMMANDS; ControlError when the cache is empty, the command unknown
        or the percentage outside 0..100 (nothing changes then)."""
        cache = self.cache
        if command not in COMMANDS:
            raise ControlError(f"command {command!r} unknown; allowed: {', '.join(COMMANDS)}")
        if cache.count == 0:
            raise ControlError("the cache is empty; no frame received yet")
        if command == "live":
            self.viewing, self.playing = None, False
            return "following the simulation"
        last, current = cache.count - 1, self.position()
        if command == "percent":
            if not 0.0 <= percent <= 100.0:  # also refuses NaN
                raise ControlError(f"percent = {percent}; must be within 0..100")
            target = cache.position_at_percent(percent)
        else:
            target = {
                "first": 0,
                "last": last,
                "next": min(current + 1, last),
                "previous": max(current - 1, 0),
                "pause": current,
                "play": current,
            }[command]
        self.viewing = target
        self.playing = command == "play" or (self.playing and command != "pause")
        if command == "play":
            self._last_play = now
        return f"viewing cached frame {cache.get(target, cache.experiments[0]).frame}"

    def stored(self) -> None:
        """A whole frame entered the ring: when it was full, the viewed frame moved one place
        toward the oldest, so keep showing the same frame."""
        if self.viewing is not None and self.cache.count == self.cache.capacity:
            self.viewing = max(0, self.viewing - 1)

    def tick(self, now: float) -> bool:
        """Playback: move to the next cached frame once the shown frame's time step has
        passed (`now` [s]); True when the shown frame changed. Stops at the newest."""
        if not self.playing or self.viewing is None:
            return False
        frame = self.cache.get(self.viewing, self.cache.experiments[0])
        if now - self._last_play < frame.requested_time_step:
            return False
        self._last_play = now
        if self.viewing >= self.cache.count - 1:
            self.playing = False
            return False
        self.viewing += 1
        return True
