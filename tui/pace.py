"""The identification's pace as the calibrate screen shows it (no Textual): the swarm reports
every iteration, the screen gets at most one step every :data:`IDENTIFY_REFRESH_S`, with the
swarm's time left from its pace so far."""

from __future__ import annotations

import time

from armcal import api

#: Seconds between two identification progress messages (the swarm reports every iteration).
IDENTIFY_REFRESH_S = 0.1


class IdentifyPace:
    """Which of the identification's steps to show, and the swarm's time left at each."""

    def __init__(self, iterations: int) -> None:
        self.iterations = iterations
        self.next_s = 0.0
        self.swarm_start_s: float | None = None

    def step(self, stage: api.Stage, iteration: int) -> tuple[bool, float | None]:
        """Whether to show this step (a stage's first always), and the swarm's seconds left
        (None: not the swarm, or its first iteration)."""
        now_s = time.monotonic()
        left_s = None
        if stage is api.Stage.SWARM:
            self.swarm_start_s = now_s if self.swarm_start_s is None else self.swarm_start_s
            if iteration > 0:
                per_s = (now_s - self.swarm_start_s) / iteration
                left_s = per_s * (self.iterations - iteration)
        shown = now_s >= self.next_s or iteration == 0
        if shown:
            self.next_s = now_s + IDENTIFY_REFRESH_S
        return shown, left_s
