"""When an arm at rest gives a pose: the stillness rule the cone and the probe captures share.

The arm is still when every joint's readings stay within ``still_tol_deg`` peak to peak over a
window at least ``hold_s`` long, no sample in it carried a fault event or a non-OK status, no
serial poll in it took longer than ``max_poll_s`` (its six joints were read too far apart to
vouch for each other), and no gap between two samples exceeded ``max_gap_s`` or ran backwards.
Anything else restarts the window. The pose is the window's mean reading. No clock of its own:
time is the samples' ``timestamp_s``.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from armcal.drivers.base import Sample


@dataclass
class StillWindow:
    """Samples since the arm came to rest: running min, max and sum, so each sample is O(1)."""

    start_s: float
    last_s: float
    low: np.ndarray
    high: np.ndarray
    total: np.ndarray
    samples: int = 1
    max_poll_s: float | None = None

    @classmethod
    def of(cls, t_s: float, angles: np.ndarray, poll_s: float | None) -> StillWindow:
        return cls(t_s, t_s, angles.copy(), angles.copy(), angles.copy(), 1, poll_s)

    def add(self, t_s: float, angles: np.ndarray, poll_s: float | None, tol_deg: float) -> bool:
        """Add a sample; False (and unchanged) if it breaks the tolerance."""
        low, high = np.minimum(self.low, angles), np.maximum(self.high, angles)
        if np.any(high - low > tol_deg):
            return False
        self.low, self.high, self.last_s = low, high, t_s
        self.total = self.total + angles
        self.samples += 1
        if poll_s is not None:
            self.max_poll_s = max(self.max_poll_s or 0.0, poll_s)
        return True

    @property
    def duration_s(self) -> float:
        return self.last_s - self.start_s

    @property
    def mean_deg(self) -> np.ndarray:
        """The pose the window gives: its mean reading (6,)."""
        return self.total / self.samples

    @property
    def span_deg(self) -> tuple[float, ...]:
        """Peak-to-peak of each joint's readings over the window."""
        return tuple(float(v) for v in self.high - self.low)


class Hold(enum.Enum):
    """What a sample did to the stillness window."""

    #: The sample broke the window (or there was none): a new one starts, or none if untrusted.
    BROKEN = "broken"
    #: Still, but not yet for ``hold_s``.
    STILL = "still"
    #: Still for ``hold_s``: :meth:`StillnessDetector.take` the window.
    HELD = "held"


def poll_duration_s(sample: Sample) -> float | None:
    """How long the sample's serial poll took (first request to last answer); None on CAN."""
    if sample.poll_start_s is None or sample.poll_end_s is None:
        return None
    return sample.poll_end_s - sample.poll_start_s


class StillnessDetector:
    """Feeds samples into the stillness window and says when the arm has been still long enough.

    :param max_poll_s: longest serial poll a still window may hold (None: polls not judged).
    """

    def __init__(
        self,
        *,
        still_tol_deg: float,
        hold_s: float,
        max_gap_s: float,
        max_poll_s: float | None = None,
    ) -> None:
        self.still_tol_deg = still_tol_deg
        self.hold_s = hold_s
        self.max_gap_s = max_gap_s
        self.max_poll_s = max_poll_s
        self.window: StillWindow | None = None

    def trusts(self, sample: Sample) -> bool:
        """No fault event, every status OK (the empty flag), and the poll not too long."""
        if sample.events or any(sample.status):
            return False
        poll_s = poll_duration_s(sample)
        return not (self.max_poll_s is not None and poll_s is not None and poll_s > self.max_poll_s)

    def feed(self, sample: Sample) -> Hold:
        """Judge one sample: an untrusted one ends the window, a moving one starts a new one."""
        if not self.trusts(sample):
            self.window = None
            return Hold.BROKEN
        t, angles = sample.timestamp_s, np.asarray(sample.angles_deg, dtype=float)
        poll_s, window = poll_duration_s(sample), self.window
        gap = window is not None and not 0 <= t - window.last_s <= self.max_gap_s
        if window is None or gap or not window.add(t, angles, poll_s, self.still_tol_deg):
            self.window = StillWindow.of(t, angles, poll_s)
            return Hold.BROKEN
        return Hold.HELD if window.duration_s >= self.hold_s else Hold.STILL

    def take(self) -> StillWindow:
        """The held window, which ends: the next pose needs a window of its own."""
        window, self.window = self.window, None
        assert window is not None, "take() follows a feed() that answered HELD"
        return window

    def restart(self) -> None:
        """Forget the window (a fault, the operator's word): stillness is judged afresh."""
        self.window = None
