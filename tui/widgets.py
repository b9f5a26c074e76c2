"""Small display widgets, each a few reactive attributes and a ``render``: screens set the
attributes, Textual repaints. State that should look different is a CSS class (``armcal.tcss``).
Text is rendered as plain ``Content``, never markup: a driver's message such as "bad frame
[crc]" must show as it is."""

from __future__ import annotations

from collections.abc import Sequence

from textual.content import Content
from textual.reactive import reactive
from textual.widget import Widget

N_JOINTS = 6
NO_STATUS = ("-",) * N_JOINTS


class PlainText(Widget):
    """A widget showing its ``text()`` as it is."""

    def text(self) -> str:
        raise NotImplementedError

    def render(self) -> Content:
        return Content(self.text())


class JointAngles(PlainText):
    """The six joint angles (deg) with each encoder's status; ``-fault`` when one is not OK."""

    angles_deg: reactive[tuple[float, ...] | None] = reactive(None)
    status: reactive[tuple[str, ...]] = reactive(NO_STATUS)

    def text(self) -> str:
        angles = self.angles_deg or (None,) * N_JOINTS
        rows = []
        for j, (angle, status) in enumerate(zip(angles, self.status, strict=True), start=1):
            text = "       ---" if angle is None else f"{angle:10.4f}"
            rows.append(f"J{j} {text} deg  {status}")
        return "\n".join(rows)

    def watch_status(self, status: tuple[str, ...]) -> None:
        self.set_class(any(s not in ("OK", "-") for s in status), "-fault")


class TipPosition(PlainText):
    """The probe tip (mm) computed with the display parameters."""

    tip_mm: reactive[tuple[float, float, float] | None] = reactive(None)

    def text(self) -> str:
        if self.tip_mm is None:
            return "tip  ---"
        x, y, z = self.tip_mm
        return f"tip  x {x:9.3f}  y {y:9.3f}  z {z:9.3f} mm"


class SinglePointError(PlainText):
    """Live single-point error: the current tip's distance from the seat's mean captured tip,
    and the seat's F = mean(E) + 3 std(E) so far (mm)."""

    seat: reactive[str] = reactive("")
    live_error_mm: reactive[float | None] = reactive(None)
    seat_f_mm: reactive[float | None] = reactive(None)

    def text(self) -> str:
        live = "---" if self.live_error_mm is None else f"{self.live_error_mm:8.4f} mm"
        f = "---" if self.seat_f_mm is None else f"{self.seat_f_mm:8.4f} mm"
        return f"seat {self.seat}  live error {live}   seat F {f}"


class FaultPanel(PlainText):
    """Fault counts by kind and the last fault's message; ``-active`` while reads fail."""

    counts: reactive[dict[str, int]] = reactive(dict, always_update=True)
    last: reactive[str] = reactive("")
    active: reactive[bool] = reactive(False)

    def text(self) -> str:
        total = sum(self.counts.values())
        kinds = ", ".join(f"{kind} {n}" for kind, n in sorted(self.counts.items()))
        head = f"faults {total}" + (f" ({kinds})" if kinds else "")
        return head + (f"\nlast: {self.last}" if self.last else "")

    def watch_active(self, active: bool) -> None:
        self.set_class(active, "-active")


class CaptureProgress(PlainText):
    """Poses captured per seat, duplicates rejected, and the capture state."""

    seat: reactive[str] = reactive("")
    counts: reactive[dict[str, int]] = reactive(dict, always_update=True)
    poses_per_seat: reactive[int] = reactive(0)
    duplicates: reactive[int] = reactive(0)
    state: reactive[str] = reactive("")

    def text(self) -> str:
        seats = "  ".join(
            f"{'>' if seat == self.seat else ' '}{seat} {n}/{self.poses_per_seat}"
            for seat, n in self.counts.items()
        )
        return f"{seats}   duplicates rejected {self.duplicates}   {self.state}"


class Prompt(PlainText):
    """What the operator should do now; its kind (``captured``, ``duplicate``...) is a class."""

    message: reactive[str] = reactive("")
    kind: reactive[str] = reactive("")

    def text(self) -> str:
        return self.message

    def watch_kind(self, old: str, new: str) -> None:
        if old:
            self.remove_class(f"-{old}")
        if new:
            self.add_class(f"-{new}")


class IdentifyProgress(PlainText):
    """The identification: stage, iteration and best F so far, and how it ended."""

    stage: reactive[str] = reactive("")
    iteration: reactive[int] = reactive(0)
    best_f_mm: reactive[float | None] = reactive(None)
    state: reactive[str] = reactive("idle")

    def text(self) -> str:
        if self.best_f_mm is None:
            return self.state
        return (
            f"{self.state}: {self.stage} iteration {self.iteration}  best F {self.best_f_mm:.5f} mm"
        )

    def watch_state(self, old: str, new: str) -> None:
        self.remove_class(f"-{old}")
        self.add_class(f"-{new}")


class RecentEvents(PlainText):
    """The latest capture events, newest last: a repaint per update, no scrolling layout (a
    ``Log`` relayouts the screen on every line, which starved the encoder threads of the GIL).
    The whole history is in the journal."""

    #: Lines kept; the widget shows as many of the newest as fit.
    KEEP = 100

    lines: reactive[tuple[str, ...]] = reactive(())

    def add(self, messages: Sequence[str]) -> None:
        if messages:
            self.lines = (*self.lines, *messages)[-self.KEEP :]

    def text(self) -> str:
        return "\n".join(self.lines[-max(self.size.height, 1) :])
