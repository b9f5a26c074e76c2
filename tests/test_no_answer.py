"""Hardware that never answers ends in bounded time with exit status 3, naming what did not
answer and what to check; an encoder falling silent after answering stays an incident."""

from __future__ import annotations

import asyncio
import json
import os
import subprocess
import sys
import time

import pytest
from capture_helpers import ScriptedSource, seats_fixture, visits  # noqa: F401 - fixture
from encoder_helpers import fresh_channel, no_leaks  # noqa: F401 - autouse

from armcal import api, cli
from armcal.acquisition.capture import CaptureMachine, CaptureSettings
from armcal.acquisition.journal import Journal
from armcal.acquisition.runner import AcquisitionRunner
from armcal.base import exit_status
from armcal.commands import tui as tui_command
from armcal.drivers.errors import EncoderTimeoutError
from armcal.tui.app import ArmcalApp

#: The issue's bound on the whole command (start-up included) on a loaded machine.
BOUND_S = 30.0


def armcal(*argv: str) -> tuple[subprocess.CompletedProcess[str], float]:
    """The command run in a child with ``--events json``, and how long it read (s): from its
    first prompt (the capture starts reading) to its end, on the child's own clock, so that
    neither its start-up nor the machine's load is counted."""
    done = subprocess.run(
        [sys.executable, "-m", "armcal", *argv, "--events", "json"],
        capture_output=True,
        text=True,
        timeout=4 * BOUND_S,  # a hang, not a slow start
    )
    events = [json.loads(line) for line in done.stdout.splitlines()]
    read_from_s = next(e["t_s"] for e in events if e["event"] == "prompt")
    return done, events[-1]["t_s"] - read_from_s


#: What ending after the answer timeout may take beyond it: one more read, the journal, the end.
ENDING_S = 5.0


def test_a_can_channel_with_no_node_exits_3_naming_the_node(tmp_path):
    journal = tmp_path / "session.json"
    argv = ["--interface", "virtual", "--channel", fresh_channel(), "--journal", str(journal)]
    argv += ["--seat-change", "auto"]  # stdin is not a terminal here
    done, read_s = armcal("acquire", "--transport", "can", *argv)
    assert done.returncode == exit_status.NO_HARDWARE, done.stderr
    assert 10.0 <= read_s < 10.0 + ENDING_S  # the default answer timeout, 10 s
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("armcal acquire: the hardware never answered: can armcal-test-")
    assert "within 10 s of opening" in last and "(node 1) did not answer" in last
    assert "check that the six nodes are powered and on CAN channel armcal-test-" in last
    assert not journal.exists()  # nothing was captured: nothing to keep


def test_a_serial_line_nobody_answers_exits_3_naming_port_baud_rate_and_parity(tmp_path):
    controller, device = os.openpty()  # a line with nothing at the other end
    try:
        port = os.ttyname(device)
        options = ["--port", port, "--parity", "N", "--baudrate", "57600", "--counts-per-rev"]
        argv = [*options, "524288", "--answer-timeout-s", "3", "--journal", str(tmp_path / "j")]
        argv += ["--seat-change", "auto"]  # stdin is not a terminal here
        done, read_s = armcal("calibrate", "--transport", "serial", *argv, "--out", "p.toml")
    finally:
        os.close(controller)
        os.close(device)
    assert done.returncode == exit_status.NO_HARDWARE, done.stderr
    assert 3.0 <= read_s < 3.0 + ENDING_S
    last = done.stderr.strip().splitlines()[-1]
    assert "the hardware never answered" in last and "within 3 s of opening" in last
    assert "joint 1 (address 1) did not answer" in last
    assert f"check port {port}: the encoders' baud rate (57600 here) and parity (N here)" in last


def test_the_api_raises_no_answer_error(tmp_path, profile):
    capture = api.capture_settings(("A",), 40)
    options = {"interface": "virtual", "channel": fresh_channel(), "counts_per_rev": 1 << 19}
    start = time.monotonic()
    with (
        api.hardware_source("can", options, answer_timeout_s=1.0) as source,
        pytest.raises(api.NoAnswerError, match=r"no answer within .* from joint 1 \(node 1\)"),
    ):
        api.acquire(source, profile, capture, tmp_path / "session.json")
    assert time.monotonic() - start < BOUND_S


class SlowSource(ScriptedSource):
    """Each read takes a millisecond: silences in the script last."""

    def _read_internal(self, timeout_s: float):
        time.sleep(0.001)
        return super()._read_internal(timeout_s)


def test_an_encoder_silent_after_answering_stays_an_incident(tmp_path, profile, seats):
    samples = list(visits(seats["A"][:3]))
    silence = [EncoderTimeoutError("joint 3 (node 3) did not answer", joint=3, node=3)] * 300
    script = iter([*samples[:40], *silence, *samples[40:]])
    settings = CaptureSettings(seats=("A",), poses_per_seat=3, hold_s=0.2, auto_seat=True)
    journal = Journal.open(tmp_path / "session.json", settings, profile.name, "scripted")
    machine = CaptureMachine(settings, profile.nominal, poses=journal.poses)
    runner = AcquisitionRunner(
        lambda: SlowSource(script).open(),
        machine,
        journal,
        read_timeout_s=0.0,
        answer_timeout_s=0.05,  # the silence lasts longer: still an incident, not an ending
    )
    result = runner.run()
    assert result.complete and journal.fault_counts == {"silent": 1}


def test_simulate_honours_the_answer_timeout(tmp_path, capsys):
    """A simulated device whose encoder 3 is silent from the start never answers: exit 3
    after ``--answer-timeout-s``, not the default 10 s."""
    schedule = tmp_path / "faults.toml"
    schedule.write_text(
        'format_version = 1\n[[fault]]\nat_s = 0.0\naction = "silence"\nnode = 3\n'
        "duration_s = 1000\n"
    )
    argv = ["acquire", "--simulate", "--sim-faults", str(schedule), "--answer-timeout-s", "2"]
    start = time.monotonic()
    status = cli.main([*argv, "--journal", str(tmp_path / "j.json")])
    assert status == exit_status.NO_HARDWARE and time.monotonic() - start < BOUND_S
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last.startswith("armcal acquire: the hardware never answered: can ")
    assert "(simulated)" in last and "within 2 s of opening" in last and "node 3" in last


def test_the_tui_on_encoders_that_never_answer_exits_3_naming_them(tmp_path, monkeypatch, capsys):
    """The live screen does not retry for ever: after ``--answer-timeout-s`` the app ends and
    ``armcal tui`` exits 3 with the message every command gives."""
    ended = []

    def launch(session):  # the command's own launch, headless
        app = ArmcalApp(session)

        async def drive():
            async with app.run_test(size=(80, 24)) as pilot:
                for _ in range(200):
                    if app.return_code is not None:
                        break
                    await pilot.pause(0.05)

        asyncio.run(drive())
        ended.append(app.return_code)
        if app.no_answer is not None:  # as the command's own launch ends
            raise app.no_answer
        return app.return_code

    monkeypatch.setattr(tui_command, "launch", launch)
    channel = fresh_channel()
    argv = ["tui", "--transport", "can", "--interface", "virtual", "--channel", channel]
    argv += ["--answer-timeout-s", "1", "--journal", str(tmp_path / "j.json")]
    assert cli.main(argv) == exit_status.NO_HARDWARE
    assert ended == [exit_status.NO_HARDWARE]
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last.startswith(f"armcal tui: the hardware never answered: can {channel}: ")
    assert "within 1 s of opening" in last and "(node 1) did not answer" in last
    assert f"check that the six nodes are powered and on CAN channel {channel}" in last
