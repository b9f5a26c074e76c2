"""Synthetic samples for the capture tests: still holds and moves between poses at 100 Hz."""

from __future__ import annotations

import numpy as np
import pytest

from armcal.calib.profile import load_profile
from armcal.drivers.base import EncoderSource, EncoderStatus, JointScaling, Sample
from armcal.sim_fixtures.arm import NO_NOISE, simulate_capture

RATE_HZ = 100.0
OK6 = (EncoderStatus.OK,) * 6


class ScriptedSource(EncoderSource):
    """Delivers the script's samples and raises its exceptions, in order, shared across reopens."""

    def __init__(self, script) -> None:
        super().__init__(JointScaling((1 << 19,) * 6))
        self.script = script

    def _open_internal(self) -> None:
        pass

    def _read_internal(self, timeout_s: float):
        item = next(self.script)
        if isinstance(item, BaseException):
            raise item
        return item

    def _close_internal(self) -> None:
        pass


def sample(t_s, angles, *, status=OK6, events=(), poll_s=None):
    poll = {}
    if poll_s is not None:
        poll = {"poll_start_s": t_s - poll_s / 2, "poll_end_s": t_s + poll_s / 2}
    return Sample(t_s, np.asarray(angles, float), (0,) * 6, status, events=events, **poll)


def visits(poses, *, t0_s=1000.0, hold_s=0.3, move_steps=20):
    """Samples of an arm moving to each pose in turn and holding it."""
    t, here = t0_s, np.asarray(poses[0], float)
    for pose in poses:
        for s in np.linspace(0, 1, move_steps)[1:-1]:
            yield sample(t, here + (pose - here) * s)
            t += 1 / RATE_HZ
        for _ in range(int(hold_s * RATE_HZ) + 1):
            yield sample(t, pose)
            t += 1 / RATE_HZ
        here = np.asarray(pose, float)


@pytest.fixture(scope="module", name="seats")
def seats_fixture():
    """Readings of poses in seats A and B of a slightly wrong (true) arm, 8 per seat."""
    capture = simulate_capture(
        load_profile(), seats=["A", "B"], n_per_seat=8, seed=3, noise=NO_NOISE
    )
    data = capture.data
    return {c: data.readings_deg[data.seats == c] for c in ("A", "B")}
