"""The question before a parameter file is written over: it names the new result's verdict and
whether the file there is known to have failed."""

from __future__ import annotations

from typing import ClassVar

from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import Footer

from armcal import api
from armcal.tui.session import Session
from armcal.tui.widgets import Para


class OverwriteQuestion(ModalScreen[bool]):
    """Asks before a parameter file is written over, naming the new result's verdict: y writes
    (the previous is kept as .bak); n, Enter or Escape keep it. Either way the attempt is
    reported and recorded."""

    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("y", "answer(True)", "Write over it"),
        Binding("n", "answer(False)", "Keep it"),
        Binding("enter", "answer(False)", "Keep it", show=False),
        Binding("escape", "answer(False)", "Keep it", show=False),
    ]

    def __init__(self, path: str, verdict: api.Verdict, old_passes: bool) -> None:
        super().__init__()
        self.path, self.verdict, self.old_passes = path, verdict, old_passes

    @classmethod
    def over(cls, session: Session, verdict: api.Verdict) -> OverwriteQuestion:
        """The question for ``verdict`` over the session's parameter file, which exists."""
        out = session.out_path
        outputs = api.Outputs(out, db=session.db, record=session.record)
        return cls(str(out), verdict, api.passing_file(out, outputs))

    def text(self) -> str:
        old = " and is not known to have failed" if self.old_passes else ""
        if self.verdict.passed:
            new = "The new result PASSES its tolerances."
        else:
            new = (
                f"The new result FAILED its tolerances ({self.verdict.reason}): do not load it "
                "into the controller."
            )
        return (
            f"{self.path} exists{old}.\n{new}\nWrite the new parameters over it? The previous "
            f"file is kept as {self.path}.bak. Either way this attempt is reported and "
            "recorded.\n\ny: write over it    n, Enter or Esc: keep it"
        )

    def compose(self) -> ComposeResult:
        with Vertical(id="question"):
            yield Para(self.text())
        yield Footer()

    def action_answer(self, answer: bool) -> None:
        self.dismiss(answer)
