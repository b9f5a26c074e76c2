"""``armcal encoders`` and ``armcal simulate-encoders`` run in-process."""

import json
import signal
import subprocess
import sys

import numpy as np
import pytest
from encoder_helpers import (  # noqa: F401 - autouse
    ctrl_c_as_in_a_terminal,
    fresh_channel,
    no_leaks,
    ramp_motion,
)

from armcal import cli
from armcal.commands import encoders
from armcal.drivers.config import RESPONSE_TIMEOUT_S
from armcal.sim_fixtures import protocol_armsim
from armcal.sim_fixtures.can_encoders import SimCanEncoders
from armcal.sim_fixtures.device import PTY_RESPONSE_TIMEOUT_S
from armcal.sim_fixtures.modbus_encoders import SimModbusLine, register_line, unregister_line

POSE_DEG = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])


@pytest.fixture
def armsim_url():
    protocol_armsim.install()
    register_line("cli", SimModbusLine(lambda t: POSE_DEG, counts_per_rev=36000))
    yield "armsim://cli"
    unregister_line("cli")
    protocol_armsim.uninstall()


def test_once_json_over_serial(armsim_url, capsys):
    argv = ["encoders", "--transport", "serial", "--port", armsim_url]
    assert cli.main([*argv, "--counts-per-rev", "36000", "--once", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(out["angles_deg"], POSE_DEG, atol=1e-9)
    assert out["status"] == ["OK"] * 6 and out["poll_end_s"] >= out["poll_start_s"]


def test_a_fault_is_shown_as_its_incident(capsys):
    line = SimModbusLine(lambda t: POSE_DEG, counts_per_rev=36000)
    register_line("cli-crc", line)
    protocol_armsim.install()
    try:
        line.bad_crc(4)
        argv = ["encoders", "--transport", "serial", "--port", "armsim://cli-crc"]
        assert cli.main([*argv, "--counts-per-rev", "36000", "--once", "--json"]) == 0
    finally:
        protocol_armsim.uninstall()
        unregister_line("cli-crc")
    out = json.loads(capsys.readouterr().out)
    (event,) = out["events"]
    assert (event["kind"], event["joint"], event["end_s"]) == ("crc", 4, None)
    assert event["incident"] > 0 and out["fault_counts"] == {"crc": 1}


def test_once_text_from_a_config_file(armsim_url, tmp_path, capsys):
    config = tmp_path / "arm.toml"
    config.write_text(
        "[encoders]\ntransport = 'serial'\ncounts_per_rev = 36000\n"
        f"[encoders.serial]\nport = '{armsim_url}'\nstatus_offset = 2\n"
    )
    assert cli.main(["encoders", "--config", str(config), "--once"]) == 0
    out = capsys.readouterr().out
    assert "J1=   1.0000" in out and "all OK" in out


def test_once_over_can_reads_resolution_by_sdo(capsys):
    channel = fresh_channel()
    with SimCanEncoders(ramp_motion, channel=channel):
        argv = ["encoders", "--transport", "can", "--interface", "virtual", "--channel", channel]
        assert cli.main([*argv, "--once", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["sync_counter"] is not None and len(out["counts"]) == 6


def test_live_view_until_ctrl_c(armsim_url, monkeypatch, capsys):
    shown = []

    def show(sample, source, as_json):
        shown.append(sample)
        if len(shown) == 3:
            raise KeyboardInterrupt

    monkeypatch.setattr(encoders, "_show", show)
    argv = ["encoders", "--transport", "serial", "--port", armsim_url, "--counts-per-rev", "36000"]
    assert cli.main([*argv, "--refresh-hz", "1000"]) == 0
    assert len(shown) == 3


def test_errors_are_one_line_and_exit_2(capsys):
    assert cli.main(["encoders", "--transport", "serial"]) == 2
    assert "needs --port and --counts-per-rev" in capsys.readouterr().err


def test_once_on_a_bus_that_never_answers_exits_3_as_the_capture_does(capsys):
    """Issue 25: ``encoders --once`` on a silent bus exited 2 where ``acquire`` exits 3. Now it
    reads through the capture's reader: the opens are retried, the failure shown once, and the
    encoders that never answered are exit 3 with the one no-answer message."""
    channel = fresh_channel()
    argv = ["encoders", "--transport", "can", "--interface", "virtual", "--channel", channel]
    assert cli.main([*argv, "--once", "--answer-timeout-s", "1.5"]) == 3
    told, fault, error = capsys.readouterr().err.splitlines()  # bus, the incident once, error
    assert told == f"CAN: virtual {channel} (interface, channel from the command line)"
    assert fault.startswith("fault: joint 1 (node 1) did not answer the SDO read")
    assert error.startswith(f"armcal encoders: the hardware never answered: can {channel}: ")
    assert "no good sample within 1.5 s" in error and "joint 1 (node 1)" in error


@pytest.mark.parametrize("transport", ["serial", "can"])
def test_simulate_encoders_prints_the_encoders_line_that_reads_it(transport, capsys):
    simulator = subprocess.Popen(
        [sys.executable, "-m", "armcal", "simulate-encoders", "--transport", transport],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        preexec_fn=ctrl_c_as_in_a_terminal,
    )
    try:
        assert simulator.stdout is not None
        line = simulator.stdout.readline().split()
        if transport == "serial":  # everything the driver needs: port, resolution, parity,
            assert line[:4] == ["armcal", "encoders", "--transport", "serial"]
            assert "--counts-per-rev" in line and "--parity" in line
            # and the answer time a pty on a loaded host keeps (not a real encoder's 50 ms)
            timeout_s = float(line[line.index("--response-timeout-s") + 1])
            assert timeout_s == PTY_RESPONSE_TIMEOUT_S > RESPONSE_TIMEOUT_S
        assert cli.main([*line[1:], "--once", "--json"]) == 0
        simulator.send_signal(signal.SIGINT)  # Ctrl-C
        assert simulator.wait(10) == 0
    finally:
        if simulator.poll() is None:  # the test failed: leave no simulator behind
            simulator.kill()
            simulator.wait()
    out = json.loads(capsys.readouterr().out)
    assert len(out["angles_deg"]) == 6 and out["fault_counts"] == {}


def test_simulate_can_with_a_fault_schedule(tmp_path, capsys):
    faults = tmp_path / "faults.toml"
    faults.write_text("format_version = 1\n[[fault]]\nat_s = 0\naction = 'silence'\nnode = 2\n")
    argv = ["simulate-encoders", "--transport", "can", "--interface", "virtual"]
    argv += ["--channel", fresh_channel(), "--duration-s", "0.05", "--faults", str(faults)]
    assert cli.main(argv) == 0
    assert "simulating 6 CiA 406 encoders" in capsys.readouterr().err


def _read_with(argv, capsys):
    channel_used = argv  # for the message
    assert cli.main(["encoders", "--transport", "can", *argv, "--once", "--json"]) == 0, (
        channel_used
    )
    captured = capsys.readouterr()
    assert json.loads(captured.out)["sync_counter"] is not None
    return captured.err


@pytest.mark.parametrize("where", ["environment", "canrc", "can.rc"])
def test_python_can_configuration_is_honoured_and_told(where, tmp_path, monkeypatch, capsys):
    import can

    channel = fresh_channel()
    monkeypatch.setenv("HOME", str(tmp_path))  # no ~/.canrc of the machine's
    for name in ("CAN_INTERFACE", "CAN_CHANNEL", "CAN_BITRATE", "CAN_CONFIG"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setattr(can, "rc", {})
    if where == "environment":
        monkeypatch.setenv("CAN_INTERFACE", "virtual")
        monkeypatch.setenv("CAN_CHANNEL", channel)
        told = "interface, channel from the environment (CAN_INTERFACE ...)"
    elif where == "canrc":
        (tmp_path / ".canrc").write_text(f"[default]\ninterface = virtual\nchannel = {channel}\n")
        told = f"interface, channel from {tmp_path / '.canrc'}"
    else:
        monkeypatch.setattr(can, "rc", {"interface": "virtual", "channel": channel})
        told = "interface, channel from can.rc"
    with SimCanEncoders(ramp_motion, channel=channel):
        err = _read_with([], capsys)
        assert f"CAN: virtual {channel} ({told})" in err
        # The command line wins over all of them, and says so.
        monkeypatch.setenv("CAN_CHANNEL", "elsewhere")
        err = _read_with(["--channel", channel], capsys)
        assert f"CAN: virtual {channel} (channel from the command line; interface from" in err
