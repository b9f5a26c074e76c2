"""Every armcal job from Python: the layer the ``armcal`` commands and the TUI stand on.

The jobs as single calls (:mod:`armcal.api.jobs`): :func:`calibrate` (check the plan, capture,
identify, write, report, record), :func:`solve` from a pose file, :func:`verify`,
:func:`history` and :func:`compare`. Their steps, for a face that shows each one: a source
(:func:`hardware_source`, :func:`simulated_source`: context managers), the capture's policy and
run (:func:`capture_settings`, :func:`check_capture_plan`, :class:`Acquisition`,
:func:`acquire`), the identification by :class:`Stage` (:func:`identify`), the outputs
(:func:`finish`, :func:`finish_verification`). Events are the dicts of :mod:`armcal.events`
(``docs/events.md``). Runnable examples are in ``docs/api.md``. A script should call
:func:`limit_blas_threads` first, as the commands do: armcal's matrices are small, and a
multi-threaded BLAS only slows them.
"""

from armcal.acquisition.capture import CaptureSettings
from armcal.acquisition.guidance import GuidanceSettings
from armcal.api.capture import (
    DEFAULT_CEILING_FACTOR,
    DEFAULT_TARGET_UM,
    Acquired,
    Acquisition,
    acquire,
    capture_settings,
    check_capture_plan,
    check_session,
    default_journal,
    session_of,
)
from armcal.api.finish import (
    Finished,
    Outputs,
    check_outputs,
    failed_beside,
    finish,
    finish_verification,
    parameter_file,
    passing_file,
)
from armcal.api.identification import Stage, identify, stages
from armcal.api.jobs import (
    Calibration,
    Compared,
    Solved,
    Verified,
    calibrate,
    check_verification_plan,
    compare,
    default_verify_journal,
    history,
    solve,
    verify,
)
from armcal.api.sources import DEFAULT_ANSWER_TIMEOUT_S, Source, hardware_source, simulated_source
from armcal.api.verdict import TOL_LENGTH_MM, TOL_POINT_MM, Tolerances, Verdict, judge
from armcal.base.blas import limit_blas_threads
from armcal.base.errors import Cancelled, NoAnswerError
from armcal.calib.identify import IdentifySettings
from armcal.calib.profile import load_profile
from armcal.calib.residuals import LengthReference
from armcal.events import Emitter

__all__ = [
    "DEFAULT_ANSWER_TIMEOUT_S",
    "DEFAULT_CEILING_FACTOR",
    "DEFAULT_TARGET_UM",
    "TOL_LENGTH_MM",
    "TOL_POINT_MM",
    "Acquired",
    "Acquisition",
    "Calibration",
    "Cancelled",
    "CaptureSettings",
    "Compared",
    "Emitter",
    "Finished",
    "GuidanceSettings",
    "IdentifySettings",
    "LengthReference",
    "NoAnswerError",
    "Outputs",
    "Solved",
    "Source",
    "Stage",
    "Tolerances",
    "Verdict",
    "Verified",
    "acquire",
    "calibrate",
    "capture_settings",
    "check_capture_plan",
    "check_outputs",
    "check_session",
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
    "parameter_file",
    "passing_file",
    "session_of",
    "simulated_source",
    "solve",
    "stages",
    "verify",
]
