"""``armcal acquire``: capture poses in each seat from the encoders into a journal and a pose file.

``--simulate`` starts simulated encoders as a separate process, like a real device
(:class:`armcal.sim_fixtures.device.SimulatedDevice`: six CAN nodes on vcan0 or a bus between
processes, or a Modbus line on a pty), moved by a simulated operator who visits every seat, and
points the driver at them: everything from the driver up is the code a real arm runs.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

from armcal import api
from armcal.acquisition.capture import MAX_POSES_PER_SEAT, CaptureSettings
from armcal.acquisition.runner import AcquisitionRunner, RunResult
from armcal.base import exit_status
from armcal.base.errors import ConfigError
from armcal.base.outputs import CommandFiles
from armcal.calib.profile import ArmProfile
from armcal.calib.residuals import LengthReference
from armcal.commands.common import (
    add_length_option,
    add_profile_option,
    bars,
    decimal,
    file_path,
    integer_in,
    lengths_dict,
    number_in,
    profile_from,
    seat_names,
    seed_type,
)
from armcal.commands.output_options import add_events_option, report_stream
from armcal.commands.source_options import add_source_options, source_config
from armcal.events import Emitter
from armcal.sim_fixtures.device import SimulatorSettings

if TYPE_CHECKING:
    from armcal.api import Acquired
    from armcal.commands.job_events import JobEvents


def register(parser: argparse.ArgumentParser) -> None:
    parser.description = __doc__
    add_acquire_options(parser, journal_required=True)
    add_guidance_options(parser)
    add_events_option(parser)
    add_length_option(parser, "with --simulate: place seat B MM from seat A (a bar); repeatable")
    parser.add_argument(
        "--out", type=file_path, metavar="poses.csv", help="pose file to write at the end"
    )
    parser.set_defaults(func=run, files=files)


def files(args: argparse.Namespace) -> CommandFiles:
    return CommandFiles({"--journal": args.journal, "--out": args.out}, acquire_inputs(args))


def acquire_inputs(args: argparse.Namespace) -> dict[str, str | None]:
    """The files an acquisition reads (besides the journal it resumes)."""
    return {"--profile": args.profile, "--config": args.config, "--sim-faults": args.sim_faults}


def add_acquire_options(parser: argparse.ArgumentParser, *, journal_required: bool) -> None:
    """Source, profile, capture and simulation options (``--length`` is the caller's)."""
    add_source_options(parser, required=False)
    _add_wait_options(parser)
    add_profile_option(parser)
    _add_session_options(parser, journal_required=journal_required)
    _add_stillness_options(parser)
    _add_simulator_options(parser)
    parser.set_defaults(target_um=None, max_poses=None)  # add_guidance_options offers them


def _add_wait_options(parser: argparse.ArgumentParser) -> None:
    """The source's waits: ``--answer-timeout-s`` and ``--give-up-s``."""
    waits = (
        (
            "--answer-timeout-s",
            api.DEFAULT_ANSWER_TIMEOUT_S,
            "encoders with no good sample this long after opening never answered: exit 3",
        ),
        (
            "--give-up-s",
            api.DEFAULT_GIVE_UP_S,
            "no good sample from the encoders for this long "
            "once they answered ends the run: exit 3, the journal kept",
        ),
    )
    for flag, wait_s, said in waits:
        parser.add_argument(
            flag,
            type=number_in(0.0, 3600.0),
            default=wait_s,
            metavar="S",
            help=f"{said} (default {wait_s:g})",
        )


def _add_session_options(parser: argparse.ArgumentParser, *, journal_required: bool) -> None:
    """The capture's seats and poses, its journal and how a seat change is told."""
    defaults = CaptureSettings()
    parser.add_argument("--seats", default="A", help="seat labels in capture order (A,B,...)")
    parser.add_argument(
        "--poses-per-seat",
        type=integer_in(1, MAX_POSES_PER_SEAT),
        default=defaults.poses_per_seat,
        help=f"poses to capture in each seat (default {defaults.poses_per_seat})",
    )
    parser.add_argument(
        "--journal",
        type=file_path,
        metavar="session.json",
        required=journal_required,
        help="session journal: written after every capture, resumed when it exists",
    )
    parser.add_argument(
        "--new-session",
        action="store_true",
        help="start a new session: an existing journal is archived beside it with its date "
        "(never deleted); a finished one is refused without this",
    )
    parser.add_argument(
        "--seat-change",
        choices=("auto", "manual"),
        help="recognise the seat from the tip (auto) or only on Enter (manual); "
        "default auto with --simulate, else manual",
    )


def _add_stillness_options(parser: argparse.ArgumentParser) -> None:
    """The capture's rules for a still, distinct pose in its seat."""
    defaults = CaptureSettings()
    # ranges: CaptureSettings' (SETTING_RANGES), checked when the settings are built
    for option, text in (
        ("--still-tol-deg", "still: every joint within this, peak to peak"),
        ("--hold-s", "still for this long before a capture"),
        ("--min-separation-deg", "joint-space distance below which a pose is a duplicate"),
        ("--seat-radius-mm", "a nominal tip farther from the seat's mean is in another seat"),
        ("--max-poll-s", "serial: a longer poll of the six encoders is not still"),
        ("--max-gap-s", "a longer gap between samples restarts the stillness window"),
    ):
        default = getattr(defaults, option[2:].replace("-", "_"))
        parser.add_argument(option, type=decimal, default=default, help=f"{text} ({default:g})")


def _add_simulator_options(parser: argparse.ArgumentParser) -> None:
    """The "simulation" group: ``--simulate`` and the simulator it starts."""
    sim = parser.add_argument_group("simulation")
    sim.add_argument(
        "--simulate",
        action="store_true",
        help="simulated encoders and operator in a child process (--transport can or serial)",
    )
    sim.add_argument("--sim-seed", type=seed_type, default=0, help="seed of the simulated arm")
    operator_s = number_in(0.0, 60.0)
    default = SimulatorSettings()
    sim.add_argument(
        "--sim-move-s", type=operator_s, default=default.move_s, help="operator: move time"
    )
    sim.add_argument(
        "--sim-hold-s", type=operator_s, default=default.hold_s, help="operator: hold time"
    )
    sim.add_argument(
        "--sim-transit-s",
        type=operator_s,
        default=default.transit_s,
        help="operator: seat-to-seat time",
    )
    sim.add_argument(
        "--sim-faults", type=file_path, metavar="FILE", help="fault schedule of the simulator"
    )


def add_guidance_options(parser: argparse.ArgumentParser) -> None:
    """``--target-um`` and ``--max-poses``: capture on until the predicted accuracy is enough."""
    guided = parser.add_argument_group("guided capture")
    guided.add_argument(
        "--target-um",
        type=number_in(0.0, 1e6),
        nargs="?",
        const=api.DEFAULT_TARGET_UM,
        metavar="UM",
        help="capture until the predicted worst point error (and, with a bar, length error) "
        f"at 2 sigma is below this (alone: {api.DEFAULT_TARGET_UM:g} um); --poses-per-seat becomes "
        "the least per seat",
    )
    guided.add_argument(
        "--max-poses",
        type=integer_in(1, 100 * MAX_POSES_PER_SEAT),
        help="most poses in all (default with --target-um: "
        f"{api.DEFAULT_CEILING_FACTOR} x seats x poses per seat)",
    )


def add_reidentify_option(parser: argparse.ArgumentParser) -> None:
    """``--reidentify`` (``calibrate``, ``tui``): a finished session's poses identified again."""
    parser.add_argument(
        "--reidentify",
        action="store_true",
        help="identify a finished session's poses again (nothing captured; recorded as such)",
    )


def capture_settings(args: argparse.Namespace) -> CaptureSettings:
    """The capture the options ask for (:func:`armcal.api.capture_settings`: its policy)."""
    return api.capture_settings(
        seat_names(args.seats),
        args.poses_per_seat,
        target_um=args.target_um,
        max_poses=args.max_poses,
        simulated=args.simulate,
        seat_change=args.seat_change,
        still_tol_deg=args.still_tol_deg,
        hold_s=args.hold_s,
        min_separation_deg=args.min_separation_deg,
        seat_radius_mm=args.seat_radius_mm,
        max_poll_s=args.max_poll_s,
        max_gap_s=args.max_gap_s,
    )


def acquire(args: argparse.Namespace, profile: ArmProfile, emitter: Emitter) -> Acquired:
    """Run the capture the options describe (:func:`armcal.api.acquire`)."""
    settings = capture_settings(args)
    refs = tuple(LengthReference(a, b, mm) for (a, b), mm in lengths_dict(args.length).items())
    guidance = api.GuidanceSettings(target_um=args.target_um, lengths=refs)
    # decided once, before a simulator starts: a finished session refused, an old journal
    # archived only as the capture begins
    plan = api.plan_session(args.journal, settings, profile, new_session=args.new_session)
    with (
        encoder_source(args, settings, profile) as source,
        telling_interrupt(args.journal),
    ):
        done = api.acquire(
            source,
            profile,
            settings,
            plan,
            guidance=guidance,
            job=api.JobContext(emitter, controls=None if settings.auto_seat else listen_for_enter),
        )
    print_acquired(done, args.journal)
    return done


def print_acquired(done: Acquired, journal_path: str | Path) -> None:
    """The guide's last word and the counts, on stderr."""
    for line in done.guidance_summary:
        print(line, file=sys.stderr)
    counts = ", ".join(f"{seat} {n}" for seat, n in done.counts.items())
    print(
        f"{done.result.poses} poses ({counts}); {done.result.duplicates} duplicates rejected; "
        f"{done.result.faults} faults; journal {journal_path}",
        file=sys.stderr,
    )


def run(args: argparse.Namespace, events: JobEvents) -> int:
    if args.length and not args.simulate:
        raise ConfigError(
            "armcal acquire uses --length only to place simulated seats (with --simulate); "
            "give the bar length to armcal solve or armcal calibrate"
        )
    profile = profile_from(args)
    done = acquire(args, profile, events.start())
    if args.out and done.journal.poses:
        done.journal.export_poses(args.out)
        print(f"wrote {len(done.journal.poses)} poses to {args.out}", file=report_stream(args))
    return stopped_status(done.result)


def stopped_status(result: RunResult) -> int:
    """0 when every seat is full, else 2: the run was stopped (stdin ended while a seat
    waited for Enter; the journal keeps what was captured)."""
    if result.complete:
        return 0
    print("stopped before every seat was full; run the same command to continue", file=sys.stderr)
    return exit_status.BAD_INPUT


@contextlib.contextmanager
def telling_interrupt(journal_path: str | Path) -> Iterator[None]:
    """Ctrl-C (re-raised by the API once the journal is saved) says how to continue."""
    try:
        yield
    except KeyboardInterrupt:
        print(
            f"stopped; {journal_path} keeps the poses: run the same command to continue",
            file=sys.stderr,
        )
        raise


def listen_for_enter(runner: AcquisitionRunner) -> None:
    """Manual seat change: Enter confirms the seat, a seat name switches to it.

    :raises ConfigError: stdin is closed (started with ``<&-``): no Enter could ever come.
    """
    stdin = sys.stdin
    if stdin is None:
        raise ConfigError(
            "--seat-change manual waits for Enter on stdin, which is closed: run it from a "
            "terminal, or with --seat-change auto"
        )

    def listen() -> None:
        print("manual seat change: press Enter once the probe is seated", file=sys.stderr)
        with contextlib.suppress(OSError, ValueError):  # a stdin closed under us ends it too
            for line in stdin:
                name = line.strip()
                if name:
                    runner.select_seat(name)
                else:
                    runner.confirm_seat()
        runner.confirmations_ended()  # no Enter can come any more: do not wait for one

    threading.Thread(target=listen, name="armcal-acquire-stdin", daemon=True).start()


def simulator_settings(args: argparse.Namespace) -> SimulatorSettings:
    """The simulator ``--simulate`` starts, as the options describe it (its operator serves the
    capture: :func:`armcal.api.simulated_source` fills in the seats and the profile)."""
    return SimulatorSettings(
        transport=args.transport or "can",
        lengths_mm=bars(args.length),
        seed=args.sim_seed,
        move_s=args.sim_move_s,
        hold_s=args.sim_hold_s,
        transit_s=args.sim_transit_s,
        faults_path=args.sim_faults,
    )


@contextlib.contextmanager
def encoder_source(
    args: argparse.Namespace,
    settings: CaptureSettings,
    profile: ArmProfile,
    simulator: SimulatorSettings | None = None,
) -> Iterator[api.Source]:
    """The options' encoders, or with ``--simulate`` a running simulator (``simulator``, by
    default :func:`simulator_settings`; :func:`armcal.api.simulated_source`) whose simulated
    operator follows the prompts. A ``--length`` places the simulated seats; on a real arm it
    only enters the identification."""
    if not args.simulate:
        backend, kwargs = source_config(args)
        described = f"{backend} from {args.config}" if args.config else None
        with api.hardware_source(
            backend,
            kwargs,
            described,
            answer_timeout_s=args.answer_timeout_s,
            give_up_s=args.give_up_s,
        ) as source:
            yield source
        return
    if args.config:
        raise ConfigError("--simulate makes its own encoders; it takes no --config")
    simulator = simulator or simulator_settings(args)
    with api.simulated_source(
        profile,
        settings,
        simulator,
        answer_timeout_s=args.answer_timeout_s,
        give_up_s=args.give_up_s,
    ) as source:
        yield source
