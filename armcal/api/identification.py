"""The identification, with its stages named once (:class:`Stage`), followed and cancelled
through its :class:`JobContext`."""

from __future__ import annotations

import enum

from armcal.acquisition.capture import CaptureSettings
from armcal.api.context import JobContext
from armcal.base.errors import Cancelled
from armcal.calib.identify import Identification, IdentifySettings
from armcal.calib.identify import identify as identify_parameters
from armcal.calib.posedata import PoseData
from armcal.calib.profile import ArmProfile
from armcal.calib.repeats import near_copies
from armcal.calib.residuals import LengthReference


class Stage(enum.Enum):
    """The stages of an identification, in order (those the algorithm and hold-out use)."""

    IDENTIFIABILITY = "identifiability"
    SWARM = "swarm"
    LEAST_SQUARES = "least squares"
    VALIDATION = "validation"
    REFIT = "refit on all poses"

    @classmethod
    def of(cls, reported: str) -> Stage:
        """The stage :func:`armcal.calib.identify.identify` reports as ``reported``."""
        if reported in ("mcso", "cso"):
            return cls.SWARM
        return cls.REFIT if reported == "refit" else cls(reported)

    def label(self, algorithm: str) -> str:
        """How a checklist names it: the swarm by its kind (``swarm (mcso)``)."""
        if self is Stage.SWARM:
            return f"swarm ({algorithm.removesuffix('+lm')})"
        return self.value


def stages(settings: IdentifySettings) -> tuple[Stage, ...]:
    """The stages an identification with ``settings`` goes through, in order."""
    refines = settings.algorithm in ("lm", "mcso+lm")
    found = [Stage.IDENTIFIABILITY]
    if settings.algorithm != "lm":
        found.append(Stage.SWARM)
    if refines:
        found.append(Stage.LEAST_SQUARES)
    found.append(Stage.VALIDATION)
    if refines and settings.holdout_fraction > 0:
        found.append(Stage.REFIT)
    return tuple(found)


def identify(
    data: PoseData,
    profile: ArmProfile,
    *,
    lengths: tuple[LengthReference, ...] = (),
    settings: IdentifySettings | None = None,
    job: JobContext | None = None,
) -> Identification:
    """:func:`armcal.calib.identify.identify` with its stages as ``stage`` events and as
    ``job.stages(stage, ...)`` calls, stopped by ``job.cancel``.

    :raises Cancelled: ``job.cancel`` was set: there is no result.
    :raises ConfigError: a length names a seat not in the data.
    :raises IdentificationError: the data cannot support an identification.
    """
    settings = settings or IdentifySettings()
    job = job or JobContext()
    emitter = job.emitter
    seats = list(data.seat_names)
    emitter.emit("identify", poses=len(data), seats=seats, algorithm=settings.algorithm)
    tell = emitter.stage_printer()

    def step(reported: str, iteration: int, best_f_mm: float) -> None:
        if job.cancelled():
            raise Cancelled("identification cancelled: nothing identified")
        tell(reported, iteration, best_f_mm)
        if job.stages is not None:
            job.stages(Stage.of(reported), iteration, best_f_mm)

    result = identify_parameters(
        data, profile, lengths=lengths, settings=settings, progress=step, cancel=job.cancel
    )
    if job.cancelled():
        raise Cancelled("identification cancelled: nothing identified")
    separation = CaptureSettings().min_separation_deg
    near = near_copies(data, separation)
    if near:  # in the summary, the report and --json, with the other notes
        result.notes.append(
            f"{near} of {len(data)} poses lie within {separation:g} deg (joint space) of another "
            "pose of their seat, closer than a capture keeps: they add little new evidence"
        )
    return result
