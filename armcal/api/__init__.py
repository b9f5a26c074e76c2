"""Every armcal job from Python: the layer the ``armcal`` commands and the TUI stand on.

The jobs as single calls (:mod:`armcal.api.jobs`): :func:`calibrate` (check the plan, capture,
identify, write, report, record), :func:`solve` from a pose file, :func:`verify`; and the
records read back (:mod:`armcal.api.recorded`): :func:`history` and :func:`compare`. Their
steps, for a face that shows each one: a source (:func:`hardware_source`,
:func:`simulated_source`: context managers), the capture's policy and run
(:func:`capture_settings`, :func:`check_capture_plan`, :func:`plan_session`,
:class:`Acquisition`, :func:`acquire`), the identification by :class:`Stage`
(:func:`identify`), judged (:class:`CalibrationResult`), the outputs (:func:`check_outputs`
before the work, then :func:`finish`, :func:`finish_verification`). Each job's events (the
dicts of :mod:`armcal.events`, ``docs/events.md``), cancel and listeners travel in one
:class:`JobContext`. Runnable examples are in ``docs/api.md``. A script should call
:func:`limit_blas_threads` first, as the commands do: armcal's matrices are small, and a
multi-threaded BLAS only slows them.

Importing ``armcal.api`` imports none of its parts: each name is loaded when first used
(:func:`__getattr__`, PEP 562), so a command's ``--help`` and a script that needs one part do not
pay for scipy and matplotlib. :data:`_HOME` names the module of each; the imports below are the
same names for type checkers.
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from armcal.acquisition.capture import CaptureSettings
    from armcal.acquisition.guidance import GuidanceSettings
    from armcal.acquisition.journal import SessionPlan
    from armcal.api.capture import (
        Acquired,
        Acquisition,
        acquire,
        capture_settings,
        check_capture_plan,
        default_journal,
        plan_session,
        session_of,
    )
    from armcal.api.context import JobContext
    from armcal.api.defaults import (
        DEFAULT_ANSWER_TIMEOUT_S,
        DEFAULT_CEILING_FACTOR,
        DEFAULT_GIVE_UP_S,
        DEFAULT_TARGET_UM,
        TOL_LENGTH_MM,
        TOL_POINT_MM,
    )
    from armcal.api.finish import (
        CheckedOutputs,
        Finished,
        Outputs,
        check_outputs,
        failed_beside,
        finish,
        finish_verification,
        passing_file,
        record_from,
    )
    from armcal.api.identification import Stage, identify, stages
    from armcal.api.jobs import (
        Calibration,
        Solved,
        Verified,
        calibrate,
        check_verification_plan,
        default_verify_journal,
        solve,
        verify,
    )
    from armcal.api.recorded import Compared, compare, history
    from armcal.api.result import CalibrationResult
    from armcal.api.reverification import (
        Reverified,
        Specification,
        Sphere,
        reverify,
        simulated_probing_source,
        simulated_specification,
    )
    from armcal.api.sources import (
        Source,
        hardware_source,
        simulated_source,
    )
    from armcal.api.verdict import Tolerances, Verdict, judge
    from armcal.base.blas import limit_blas_threads
    from armcal.base.errors import Cancelled, NoAnswerError
    from armcal.calib.identify import IdentifySettings
    from armcal.calib.profile import load_profile
    from armcal.calib.residuals import LengthReference
    from armcal.events import Emitter
    from armcal.sim_fixtures.device import SimulatorSettings

#: Each public name, and the module it is loaded from when first used.
_HOME = {
    "DEFAULT_ANSWER_TIMEOUT_S": "armcal.api.defaults",
    "DEFAULT_CEILING_FACTOR": "armcal.api.defaults",
    "DEFAULT_GIVE_UP_S": "armcal.api.defaults",
    "DEFAULT_TARGET_UM": "armcal.api.defaults",
    "TOL_LENGTH_MM": "armcal.api.defaults",
    "TOL_POINT_MM": "armcal.api.defaults",
    "CaptureSettings": "armcal.acquisition.capture",
    "SessionPlan": "armcal.acquisition.journal",
    "GuidanceSettings": "armcal.acquisition.guidance",
    "Acquired": "armcal.api.capture",
    "Acquisition": "armcal.api.capture",
    "acquire": "armcal.api.capture",
    "capture_settings": "armcal.api.capture",
    "check_capture_plan": "armcal.api.capture",
    "plan_session": "armcal.api.capture",
    "default_journal": "armcal.api.capture",
    "session_of": "armcal.api.capture",
    "CheckedOutputs": "armcal.api.finish",
    "Finished": "armcal.api.finish",
    "Outputs": "armcal.api.finish",
    "check_outputs": "armcal.api.finish",
    "finish": "armcal.api.finish",
    "failed_beside": "armcal.api.finish",
    "finish_verification": "armcal.api.finish",
    "passing_file": "armcal.api.finish",
    "record_from": "armcal.api.finish",
    "CalibrationResult": "armcal.api.result",
    "JobContext": "armcal.api.context",
    "Stage": "armcal.api.identification",
    "identify": "armcal.api.identification",
    "stages": "armcal.api.identification",
    "Calibration": "armcal.api.jobs",
    "Compared": "armcal.api.recorded",
    "Solved": "armcal.api.jobs",
    "Verified": "armcal.api.jobs",
    "calibrate": "armcal.api.jobs",
    "check_verification_plan": "armcal.api.jobs",
    "compare": "armcal.api.recorded",
    "default_verify_journal": "armcal.api.jobs",
    "history": "armcal.api.recorded",
    "Reverified": "armcal.api.reverification",
    "Specification": "armcal.api.reverification",
    "Sphere": "armcal.api.reverification",
    "reverify": "armcal.api.reverification",
    "simulated_probing_source": "armcal.api.reverification",
    "simulated_specification": "armcal.api.reverification",
    "solve": "armcal.api.jobs",
    "verify": "armcal.api.jobs",
    "Source": "armcal.api.sources",
    "hardware_source": "armcal.api.sources",
    "simulated_source": "armcal.api.sources",
    "Tolerances": "armcal.api.verdict",
    "Verdict": "armcal.api.verdict",
    "judge": "armcal.api.verdict",
    "limit_blas_threads": "armcal.base.blas",
    "Cancelled": "armcal.base.errors",
    "NoAnswerError": "armcal.base.errors",
    "IdentifySettings": "armcal.calib.identify",
    "load_profile": "armcal.calib.profile",
    "LengthReference": "armcal.calib.residuals",
    "Emitter": "armcal.events",
    "SimulatorSettings": "armcal.sim_fixtures.device",
}

__all__ = [
    "DEFAULT_ANSWER_TIMEOUT_S",
    "DEFAULT_CEILING_FACTOR",
    "DEFAULT_GIVE_UP_S",
    "DEFAULT_TARGET_UM",
    "TOL_LENGTH_MM",
    "TOL_POINT_MM",
    "Acquired",
    "Acquisition",
    "Calibration",
    "CalibrationResult",
    "Cancelled",
    "CaptureSettings",
    "CheckedOutputs",
    "Compared",
    "Emitter",
    "Finished",
    "GuidanceSettings",
    "IdentifySettings",
    "JobContext",
    "LengthReference",
    "NoAnswerError",
    "Outputs",
    "Reverified",
    "SessionPlan",
    "SimulatorSettings",
    "Solved",
    "Source",
    "Specification",
    "Sphere",
    "Stage",
    "Tolerances",
    "Verdict",
    "Verified",
    "acquire",
    "calibrate",
    "capture_settings",
    "check_capture_plan",
    "check_outputs",
    "check_verification_plan",
    "compare",
    "default_journal",
    "default_verify_journal",
    "failed_beside",
    "finish",
    "finish_verification",
    "hardware_source",
    "history",
    "identify",
    "judge",
    "limit_blas_threads",
    "load_profile",
    "passing_file",
    "plan_session",
    "record_from",
    "reverify",
    "session_of",
    "simulated_probing_source",
    "simulated_source",
    "simulated_specification",
    "solve",
    "stages",
    "verify",
]


def __getattr__(name: str) -> Any:
    """The public name ``name``, imported from its module on first use and kept."""
    home = _HOME.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])


class _Api(types.ModuleType):
    """The package, keeping its names: the import system sets each part on its package as it
    loads it, so ``armcal.api.finish`` (the module) would hide :func:`finish`."""

    def __setattr__(self, name: str, value: object) -> None:
        if name in _HOME and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Api
