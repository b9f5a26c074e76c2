"""Small display widgets, each a few reactive attributes and a ``render``: screens set the
attributes, Textual repaints. State that should look different is a CSS class (``armcal.tcss``).
Text is rendered as plain ``Content`` (:func:`plain`), never markup: a driver's message such
as "bad frame [crc]", a file named ``[/]x.toml`` must show as they are."""

from __future__ import annotations

from collections.abc import Sequence

from textual.content import Content
from textual.geometry import Size
from textual.reactive import reactive
from textual.widget import Widget
from textual.widgets import Static

from armcal.base.escaping import terminal_text
from armcal.tui.faults import counts_text
from armcal.tui.units import length, plural, um, wrap

N_JOINTS = 6
NO_STATUS = ("-",) * N_JOINTS
#: Statuses that mean the joint's angle is not being read (its row is red, its angle stale).
FAULTED = ("FAULT",)


def plain(text: str, style: str = "") -> Content:
    """``text`` as it is, in ``style``: never markup, and its control characters escaped
    (:func:`armcal.base.escaping.terminal_text`), since ``Content`` sends ESC, C1 and bidi
    controls in a name or path raw to the terminal. Every text the screens show is made here."""
    shown = terminal_text(text)
    return Content.styled(shown, style) if style else Content(shown)


class PlainText(Widget):
    """A widget showing its ``text()`` as it is."""

    def text(self) -> str:
        raise NotImplementedError

    def render(self) -> Content:
        return plain(self.text())


class KindClass(Widget):
    """A widget whose ``kind`` reactive is mirrored as the CSS class ``-<kind>``."""

    kind: reactive[str] = reactive("")

    def watch_kind(self, old: str, new: str) -> None:
        if old:
            self.remove_class(f"-{old}")
        if new:
            self.add_class(f"-{new}")


class Banner(KindClass):
    """The step and the next action, always; below it the latest word from the workflow.
    ``kind`` (``step``, ``paused``, ``done``, ``fail``...) colours it. Both wrap whole
    (:func:`armcal.tui.units.wrap`: "(95 % bound)" is never split)."""

    action: reactive[str] = reactive("")
    detail: reactive[str] = reactive("")

    def _lines(self) -> tuple[list[str], list[str]]:
        width = self.size.width or 78  # escaped before wrapping, as Para's text
        action, detail = terminal_text(self.action), terminal_text(self.detail)
        return wrap(action, width), wrap(detail, width) if detail else []

    def render(self) -> Content:
        head, detail = self._lines()
        return Content("\n").join([*(plain(line, "bold") for line in head), *map(plain, detail)])

    def watch_action(self) -> None:
        self._fit()

    def watch_detail(self) -> None:
        self._fit()

    def on_resize(self) -> None:
        self._fit()

    def _fit(self) -> None:
        """As many lines as the wrapped text needs: a relayout only when that changes (the
        texts change several times a second while capturing)."""
        lines = sum(map(len, self._lines()))
        if self.styles.height is None or self.styles.height.value != lines:
            self.styles.height = lines


class Para(PlainText):
    """Text wrapped whole at its width (:func:`armcal.tui.units.wrap`): a figure never parted
    from its unit, a bar from its length; plain, never markup."""

    body: reactive[str] = reactive("", layout=True)

    def __init__(self, text: str = "", *, id: str | None = None) -> None:
        super().__init__(id=id)
        self.set_reactive(Para.body, text)

    def text(self) -> str:
        return "\n".join(self._lines(self.size.width or 78))

    def get_content_height(self, container: Size, viewport: Size, width: int) -> int:
        return len(self._lines(width)) if self.body else 0

    def _lines(self, width: int) -> list[str]:
        # escaped before wrapping: textwrap would turn a name's CR or tab into a space
        return wrap(terminal_text(self.body), width)


class JointAngles(Widget):
    """The six joint angles (deg) with each encoder's status. A joint whose status is
    ``FAULT`` is red, and every angle is marked stale while ``stale`` (no sample is arriving:
    the angles are the last ones read); ``-fault`` when any joint is not OK."""

    angles_deg: reactive[tuple[float, ...] | None] = reactive(None)
    status: reactive[tuple[str, ...]] = reactive(NO_STATUS)
    stale: reactive[bool] = reactive(False)
    #: Per joint, the arc (deg) swept so far (None: no such column).
    swept_deg: reactive[tuple[float, ...] | None] = reactive(None)

    def render(self) -> Content:
        angles = self.angles_deg or (None,) * N_JOINTS
        rows = []
        for j, (angle, status) in enumerate(zip(angles, self.status, strict=True), start=1):
            value = "       ---" if angle is None else f"{angle:10.4f}"
            mark = " stale" if self.stale and angle is not None else ""
            row = f"J{j} {value} deg  {status}{mark}"
            if self.swept_deg is not None:
                row = f"{row:<30}{self.swept_deg[j - 1]:4.0f} deg swept"
            rows.append(plain(row, "bold $error") if status in FAULTED else plain(row))
        return Content("\n").join(rows)

    def watch_status(self, status: tuple[str, ...]) -> None:
        self.set_class(any(s not in ("OK", "-") for s in status), "-fault")

    def watch_stale(self, stale: bool) -> None:
        self.set_class(stale, "-stale")


class TipPosition(PlainText):
    """The probe tip (mm) computed with the display parameters."""

    tip_mm: reactive[tuple[float, float, float] | None] = reactive(None)

    def text(self) -> str:
        if self.tip_mm is None:
            return "tip  ---"
        x, y, z = self.tip_mm
        return f"tip x {x:.3f}  y {y:.3f}  z {z:.3f} mm"


class SinglePointError(PlainText):
    """Live single-point error: the current tip's distance from the seat's mean captured tip,
    the seat's F = mean(E) + 3 std(E) so far, and the duplicates rejected."""

    seat: reactive[str] = reactive("")
    live_error_mm: reactive[float | None] = reactive(None)
    seat_f_mm: reactive[float | None] = reactive(None)
    duplicates: reactive[int] = reactive(0)
    #: Whose parameters the tip is computed with ("nominal", "params.toml").
    basis: reactive[str] = reactive("nominal")
    #: A tip further than this (mm) from the seat's mean is not in the seat.
    radius_mm: reactive[float] = reactive(float("inf"))

    def text(self) -> str:
        live = "---" if self.live_error_mm is None else length(1000 * self.live_error_mm)
        f = "---" if self.seat_f_mm is None else length(1000 * self.seat_f_mm)
        tip = f"seat {self.seat}: tip {live} off its mean"
        if self.live_error_mm is not None and self.live_error_mm > self.radius_mm:
            tip = f"tip not in seat {self.seat} ({live} away)"  # never "seat B: 261 mm off"
        return f"{tip}, seat F {f} ({self.basis}); {plural(self.duplicates, 'duplicate')}"


class GuidedForecast(PlainText):
    """A guided capture's forecast (``--target-um``): the predicted worst point and length
    errors (2 sigma) of the poses so far against the target, why it waits, and the range of
    poses the target needs (``notice``). Hidden (``-off``) without a target."""

    target_um: reactive[float | None] = reactive(None)
    poses: reactive[int] = reactive(0)
    point_um: reactive[float | None] = reactive(None)
    length_um: reactive[float | None] = reactive(None)
    reached: reactive[bool] = reactive(False)
    notice: reactive[str] = reactive("", layout=True)
    #: Why the forecast has not moved: it waits for a new seat's first poses.
    waiting: reactive[str] = reactive("", layout=True)

    def text(self) -> str:
        if self.target_um is None:
            return ""
        if self.point_um is None:
            line = f"target {self.target_um:g} um (2 sigma): forecast after the first poses"
        else:
            target = self.target_um
            figures = f"point {deciding(self.point_um, target)}"
            if self.length_um is not None:
                figures += f", length {deciding(self.length_um, target)}"
            state = f"< {target:g} um REACHED" if self.reached else f"target {target:g} um"
            line = f"predicted worst {figures} um (2 sigma, {self.poses} poses); {state}"
        return "\n".join(t for t in (line, self.waiting, self.notice) if t)

    def watch_target_um(self, target_um: float | None) -> None:
        self.set_class(target_um is None, "-off")


class FaultPanel(PlainText):
    """Fault incidents counted by kind, and the latest told in a few words by joint
    (:func:`armcal.tui.faults.incident_lines`); ``-active`` while one stops the data or is new."""

    counts: reactive[dict[str, int]] = reactive(dict, layout=True)
    lines: reactive[tuple[str, ...]] = reactive((), layout=True)
    active: reactive[bool] = reactive(False)

    def text(self) -> str:
        return "\n".join([counts_text(self.counts), *self.lines])

    def watch_active(self, active: bool) -> None:
        self.set_class(active, "-active")


def deciding(value_um: float, target_um: float) -> str:
    """``value_um`` with one decimal, or as many more as show which side of the target it is
    (7.97 against 8, never "8.0")."""
    for digits in range(1, 5):
        text = f"{value_um:.{digits}f}"
        if (float(text) < target_um) == (value_um < target_um) and float(text) != target_um:
            return text
    return f"{value_um:.4f}"


def bar(done: int, total: int, width: int) -> str:
    """A progress bar of ``width`` cells, full blocks for what is done."""
    filled = 0 if total <= 0 else min(width, round(width * done / total))
    return "█" * filled + "░" * (width - filled)


class SeatBars(PlainText):
    """A bar per seat (``>`` marks the current one) and the pace of the current seat (poses
    per minute, time left) while it needs poses. The bars are as wide as fit on one line
    (3 to 10 cells); the pace goes on a line of its own when it does not fit beside them."""

    seat: reactive[str] = reactive("")
    counts: reactive[dict[str, int]] = reactive(dict, layout=True)
    poses_per_seat: reactive[int] = reactive(0)
    poses_per_min: reactive[float | None] = reactive(None)
    time_left_s: reactive[float | None] = reactive(None)

    #: Cells of each seat's bar, at most and at least.
    BAR = 10
    LEAST_BAR = 3

    def _seats(self, cells: int) -> str:
        return "  ".join(
            f"{'>' if seat == self.seat else ' '}{seat} {bar(n, self.poses_per_seat, cells)}"
            f" {n}/{self.poses_per_seat}"
            for seat, n in self.counts.items()
        )

    def text(self) -> str:
        width = self.size.width or 78
        cells = next(
            (c for c in range(self.BAR, self.LEAST_BAR, -1) if len(self._seats(c)) <= width),
            self.LEAST_BAR,
        )
        seats = self._seats(cells)
        if self.poses_per_min is None or not self.time_left_s:
            return seats
        pace = f"{self.poses_per_min:.0f} poses/min, {_duration(self.time_left_s)} left"
        if len(seats) + 3 + len(pace) <= width:
            return f"{seats}   {pace}"
        return f"{seats}\n{pace}"


class Coverage(Widget):
    """Per joint, the arc (deg) its readings cover in the current seat
    (:func:`armcal.acquisition.guidance.joint_coverage_deg`), against the least swing asked of it
    where one is (a joint short of it is highlighted)."""

    seat: reactive[str] = reactive("")
    covered_deg: reactive[tuple[float, ...] | None] = reactive(None, layout=True)
    swing_deg: reactive[tuple[float | None, ...]] = reactive((None,) * N_JOINTS)

    def render(self) -> Content:
        if self.covered_deg is None:
            return plain(f"coverage in {self.seat}: ---")
        parts: list[Content] = [plain(f"coverage in {self.seat}:")]
        for j, (covered, swing) in enumerate(zip(self.covered_deg, self.swing_deg, strict=True)):
            text = f" J{j + 1} {covered:.0f}" + ("" if swing is None else f"/{swing:.0f}")
            short = swing is not None and covered < swing
            parts.append(plain(text, "bold $warning") if short else plain(text))
        return plain("").join([*parts, plain(" deg")])


def _duration(seconds: float) -> str:
    if seconds < 90:
        return f"about {seconds:.0f} s"
    return f"about {seconds / 60:.0f} min"


class RecentEvents(PlainText):
    """The latest capture events, newest last, each wrapped whole (a figure is never cut): a
    repaint per update, no scrolling layout (a ``Log`` relayouts the screen on every line,
    which starved the encoder threads of the GIL). The whole history is in the journal."""

    #: Lines kept; the widget shows as many of the newest as fit.
    KEEP = 100

    lines: reactive[tuple[str, ...]] = reactive(())

    def __init__(self, title: str) -> None:
        super().__init__()
        self.border_title = title

    def add(self, messages: Sequence[str]) -> None:
        if messages:
            self.lines = (*self.lines, *messages)[-self.KEEP :]

    def watch_lines(self, lines: tuple[str, ...]) -> None:
        self.set_class(not lines, "-empty")

    def text(self) -> str:
        height, width = max(self.size.height, 1), max(self.size.width, 20)
        rows: list[str] = []
        for line in reversed(self.lines):
            rows[:0] = wrap(line, width)
            if len(rows) >= height:
                break
        return "\n".join(rows[-height:])


class IdentifyStages(PlainText):
    """The identification's stages as a checklist: done, running (with the swarm's iteration,
    share and time left), to come; and the one F figure with what it means."""

    stages: reactive[tuple[str, ...]] = reactive((), layout=True)
    current: reactive[int] = reactive(-1)
    iteration: reactive[int] = reactive(0)
    iterations: reactive[int] = reactive(0)
    time_left_s: reactive[float | None] = reactive(None)
    best_f_mm: reactive[float | None] = reactive(None, layout=True)
    #: The stages all ran.
    finished: reactive[bool] = reactive(False, layout=True)

    def text(self) -> str:
        if self.finished:  # one line, so the result below has the room
            return f"[x] {', '.join(self.stages)}"
        rows = []
        for k, stage in enumerate(self.stages):
            done = k < self.current
            mark = "[x]" if done else "[>]" if k == self.current else "[ ]"
            row = f"{mark} {stage}"
            if k == self.current and not done and stage.startswith("swarm") and self.iterations:
                share = 100 * self.iteration // self.iterations
                row += f"  {self.iteration}/{self.iterations} {share} %"
                if self.time_left_s is not None:
                    row += f"  {_duration(self.time_left_s)} left"
            rows.append(row)
        if self.best_f_mm is not None:
            rows.append(
                f"F {um(1000 * self.best_f_mm)} um = mean + 3 std of the training poses' tip "
                "distances from their seat's mean tip (lower is better)"
            )
        return "\n".join(rows)


class ResultCard(Static):
    """The result card: the verdict, before/after and the parameter changes; once written,
    where everything went on top of them. A ``Static`` updated twice a result, not a
    ``render`` per frame: the card is drawn once."""

    def __init__(self) -> None:
        super().__init__(id="card")
        #: The card's lines below what was written.
        self.lines: list[Content] = []

    def show(self, lines: Sequence[str]) -> None:
        self.lines = [plain(line) for line in lines]
        self.update(Content("\n").join(self.lines))

    def show_written(self, went: Sequence[str]) -> None:
        self.update(Content("\n").join([*map(plain, went), plain(""), *self.lines]))
