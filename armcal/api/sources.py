"""Where the encoders are: real ones (:func:`hardware_source`), simulated ones
(:func:`simulated_source`), or any opener of an :class:`~armcal.drivers.base.EncoderSource`
(:class:`Source` itself). Both functions are context managers: what a source started ends with
its block."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from armcal.acquisition.capture import CaptureSettings
from armcal.acquisition.seatbook import compile_kernels
from armcal.api.defaults import DEFAULT_ANSWER_TIMEOUT_S, DEFAULT_GIVE_UP_S
from armcal.base.errors import ConfigError, NoAnswerError
from armcal.calib.profile import ArmProfile
from armcal.drivers import open_source
from armcal.drivers.base import EncoderSource
from armcal.sim_fixtures.device import SimulatedDevice, SimulatorSettings


@dataclass(frozen=True)
class Source:
    """Where the encoders are: a :mod:`drivers` backend and its keyword arguments.

    ``truth`` is a simulated arm's true parameter vector (27,), None for a real arm;
    ``operators`` are told each prompt's instruction (``{"op": "seat", "seat": "B"}``): a
    simulated operator follows them. ``opener``, when given, opens the encoders instead of the
    backend (an encoder source of one's own, a test's puppet). ``answer_timeout_s``: encoders
    with no good sample this long after the open never answered (``NoAnswerError``; None: wait
    for ever); ``give_up_s``: a capture with no good sample this long after one came gives the
    encoders up (``NoAnswerError``).
    """

    backend: str
    kwargs: Mapping[str, Any]
    description: str = ""
    truth: np.ndarray | None = None
    operators: tuple[Callable[[Mapping[str, object]], None], ...] = ()
    opener: Callable[[], EncoderSource] | None = None
    answer_timeout_s: float | None = DEFAULT_ANSWER_TIMEOUT_S
    give_up_s: float = DEFAULT_GIVE_UP_S

    def __post_init__(self) -> None:
        if not self.give_up_s > 0:
            raise ConfigError(f"give_up_s must be positive, got {self.give_up_s!r}")

    def never_answered(self, err: NoAnswerError) -> NoAnswerError:
        """``err`` naming these encoders and what to check (every face says it so)."""
        return NoAnswerError(f"{self.description}: {err}; {self.checklist()}")

    def checklist(self) -> str:
        """What to check when these encoders never answer."""
        if self.backend == "can":
            channel = self.kwargs.get("channel", "?")
            interface = self.kwargs.get("interface", "socketcan")
            return (
                f"check that the six nodes are powered and on CAN channel {channel} (python-can "
                f"interface {interface}) with node IDs 1 to 6 (or the configured ones), at the "
                "bus's bit rate, on a terminated bus"
            )
        if self.backend == "serial":
            port = self.kwargs.get("port", "?")
            baud = self.kwargs.get("baudrate", 115200)
            parity = self.kwargs.get("parity", "E")
            return (
                f"check port {port}: the encoders' baud rate ({baud} here) and parity ({parity} "
                "here) must be theirs, their Modbus addresses 1 to 6 (or the configured ones), "
                "the wiring and the power"
            )
        return f"check {self.description}: the connection and the power"

    def open(self) -> EncoderSource:
        """Open the encoders (each call a new connection: the runner reopens after a fault).

        :raises DriverError: they cannot be opened.
        """
        if self.opener is not None:
            return self.opener()
        return open_source(self.backend, **self.kwargs)


@contextlib.contextmanager
def hardware_source(
    backend: str,
    kwargs: Mapping[str, Any],
    description: str | None = None,
    *,
    answer_timeout_s: float | None = DEFAULT_ANSWER_TIMEOUT_S,
    give_up_s: float = DEFAULT_GIVE_UP_S,
) -> Iterator[Source]:
    """Real encoders (``"can"`` or ``"serial"`` and the driver's options, as a config file's
    ``[encoders]`` gives them): the same shape as :func:`simulated_source`, so a script swaps one
    for the other. Encoders that give no good sample within ``answer_timeout_s`` of the open
    never answered: the capture raises ``NoAnswerError``, naming them and what to check; so it does
    when no good sample has come for ``give_up_s`` later on."""
    if answer_timeout_s is not None and not answer_timeout_s > 0:
        raise ConfigError(f"answer_timeout_s must be positive, got {answer_timeout_s!r}")
    where = kwargs.get("channel") or kwargs.get("port") or ""
    described = description or f"{backend} {where}".strip()
    yield Source(
        backend, dict(kwargs), described, answer_timeout_s=answer_timeout_s, give_up_s=give_up_s
    )


@contextlib.contextmanager
def simulated_source(
    profile: ArmProfile,
    capture: CaptureSettings,
    simulator: SimulatorSettings | None = None,
    *,
    answer_timeout_s: float | None = DEFAULT_ANSWER_TIMEOUT_S,
    give_up_s: float = DEFAULT_GIVE_UP_S,
) -> Iterator[Source]:
    """Simulated encoders in a child process (:class:`armcal.sim_fixtures.device.SimulatedDevice`),
    as ``simulator`` describes them (transport, seed, bars, fault schedule, the operator's move,
    hold and seat-to-seat times; default :class:`SimulatorSettings`), running until the block
    ends. Its simulated operator serves ``capture`` (its seats and poses per seat, which replace
    the settings' own) on ``profile``'s arm, and follows the prompts' instructions.
    ``answer_timeout_s`` and ``give_up_s`` as :func:`hardware_source`'s: a simulated device whose
    faults silence every encoder from the start never answers either.

    :raises ConfigError: the operator holds still no longer than the capture needs.
    """
    simulator = simulator or SimulatorSettings()
    if not simulator.hold_s > capture.hold_s:  # else it never holds still long enough: a hang
        raise ConfigError(
            f"the simulated operator holds still {simulator.hold_s:g} s (--sim-hold-s), not "
            f"longer than the {capture.hold_s:g} s a capture needs (--hold-s): no pose could be "
            "captured"
        )
    compile_kernels(profile.nominal)  # before the device's clock (and its fault schedule) starts
    builtin = profile.source.startswith("builtin:")
    serving = replace(
        simulator,
        seats=capture.seats,
        poses_per_seat=capture.poses_per_seat,
        profile_path=None if builtin else profile.source,
    )
    with SimulatedDevice(serving) as device:
        kwargs = device.driver_kwargs
        where = kwargs.get("channel") or kwargs.get("port")
        description = f"{device.backend} {where} (simulated)"
        yield Source(
            device.backend,
            kwargs,
            description,
            device.truth,
            (device.tell_operator,),
            answer_timeout_s=answer_timeout_s,
            give_up_s=give_up_s,
        )
