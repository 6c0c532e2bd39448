"""The analysis of one scene, without ROS: the frame cache, what the histograms show and which
frame is viewed, composed as the analysis node uses them.

The node hands in every received frame (`add`) and asks, for a frame to show, the histogram of
an experiment's forces (`histogram`): its counts come from the scope's values (this frame of
one or every experiment, or every cached or recorded frame), recomputed at most once a second
while the cache grows, since a cache-scope pass reads every frame.
"""

from __future__ import annotations

import numpy as np

from .cache import Frame, FrameCache
from .histogram import Histogram
from .navigation import Navigator
from .policy import HistogramPolicy

CACHE_SCOPE_REFRESH = 1.0  # [s] the longest a cache-scope reference is kept while frames arrive


class AnalysisSession:
    """cache: the ring of frames; recorded(kind, names): every recorded |force| of the
    experiments (names None: all) when the cache was filled from a recording, else None."""

    def __init__(self, cache: FrameCache, *, recorded=None, policy: HistogramPolicy | None = None):
        self.cache = cache
        self.policy = policy or HistogramPolicy()
        self.navigator = Navigator(cache)
        self._recorded = recorded
        self._scope_values: dict = {}  # (kind, key) -> (frame count, when [s], values)

    def add(self, experiment: str, frame: Frame) -> bool:
        """One experiment's frame; True when it completed a frame in the ring."""
        stored = self.cache.add(experiment, frame)
        if stored:
            self.navigator.stored()
        return stored

    def configure(self, **choice) -> str:
        """HistogramPolicy.configure; the cache-scope values are taken anew."""
        text = self.policy.configure(**choice)
        self._scope_values.clear()
        return text

    def histogram(self, experiment: str, vectors: np.ndarray, *, now: float) -> Histogram:
        """The histogram colouring `experiment`'s vertices, of their force `vectors` (n, 3)
        [N] of the chosen kind, at the frame shown; `now` [s] dates the cache-scope values."""
        values = np.linalg.norm(np.asarray(vectors, float).reshape(-1, 3), axis=1)
        key = self.policy.key(experiment)
        choice = self.policy.choice
        if choice.scope == "cache":
            reference = self._cache_values(key, now)
        elif choice.all_experiments:
            reference = self._frame_values_all(values)
        else:
            reference = values
        return self.policy.histogram(key, values, reference)

    def shown(self) -> list[tuple[int, str, Frame]]:
        """(index, name, frame) of every experiment at the cache position viewed."""
        position = self.navigator.position()
        return [(i, n, self.cache.get(position, n)) for i, n in enumerate(self.cache.experiments)]

    def _frame_values_all(self, values: np.ndarray) -> np.ndarray:
        """The shown frame's values of every experiment (the newest cached frame while live)."""
        if self.cache.count == 0:
            return values
        position = self.navigator.position()
        chunks = []
        for name in self.cache.experiments:
            vectors = getattr(self.cache.get(position, name), self.policy.choice.force)
            if vectors is not None:
                chunks.append(np.linalg.norm(vectors, axis=1))
        return np.concatenate(chunks) if chunks else values

    def _cache_values(self, key: str, now: float) -> np.ndarray:
        kind = self.policy.choice.force
        count = self.cache.count
        held = self._scope_values.get((kind, key))
        if held is not None and (held[0] == count or now - held[1] < CACHE_SCOPE_REFRESH):
            return held[2]
        names = None if key == "*" else (key,)
        if self._recorded is not None:
            values = self._recorded(kind, names)
        else:
            values = self.cache.magnitudes(kind, None if names is None else list(names))
        self._scope_values[(kind, key)] = (count, now, values)
        return values
