"""Fault schedules of the simulated encoders, read from TOML and applied on time."""

from pathlib import Path

import pytest
from encoder_helpers import (  # noqa: F401 - autouse fixture
    SHORT_TIMEOUT_S,
    TIMEOUT_S,
    fresh_channel,
    no_leaks,
    ramp_motion,
)

from armcal.base.errors import ConfigError, DataFileError
from armcal.drivers import open_source
from armcal.drivers.errors import EncoderTimeoutError, PortLostError
from armcal.sim_fixtures import can_encoders, modbus_encoders, protocol_armsim
from armcal.sim_fixtures.faults import FaultStep, load_schedule


def test_schedule_file(tmp_path):
    path = tmp_path / "faults.toml"
    path.write_text(
        "format_version = 1\n"
        "[[fault]]\nat_s = 2.0\naction = 'alarm'\nnode = 3\nduration_s = 1.0\n"
        "[[fault]]\nat_s = 1.0\naction = 'drop'\nnode = 1\ncount = 5\n"
    )
    steps = load_schedule(path, can_encoders.ACTIONS)
    assert steps == [FaultStep(1.0, "drop", 1, 5), FaultStep(2.0, "alarm", 3, 1, 1.0)]
    path.write_text("format_version = 1\n[[fault]]\nat_s = 0\naction = 'explode'\n")
    with pytest.raises(ConfigError, match="unknown action 'explode'"):
        load_schedule(path, can_encoders.ACTIONS)
    path.write_text("[[fault]]\nat_s = 0\naction = 'drop'\n")
    with pytest.raises(DataFileError, match="format_version"):
        load_schedule(path, can_encoders.ACTIONS)
    path.write_text("format_version = 1\n[[fault]]\nwhen = 0\n")
    with pytest.raises(DataFileError, match="fault 1"):
        load_schedule(path, can_encoders.ACTIONS)


@pytest.mark.parametrize(
    ("name", "actions"),
    [("can_faults.toml", can_encoders.ACTIONS), ("modbus_faults.toml", modbus_encoders.ACTIONS)],
)
def test_demonstration_schedules_load(name, actions):
    steps = load_schedule(Path(can_encoders.__file__).parent / name, actions)
    assert len({s.action for s in steps}) == len(steps) >= 6


def test_can_schedule_silences_a_node_for_a_while():
    channel = fresh_channel()
    steps = [FaultStep(0.0, "silence", 4, duration_s=0.5)]
    with (
        can_encoders.SimCanEncoders(ramp_motion, channel=channel, faults=steps),
        open_source(
            "can", interface="virtual", channel=channel, counts_per_rev=1 << 19, sdo_timeout_s=0.05
        ) as src,
    ):
        with pytest.raises(EncoderTimeoutError, match=r"joint 4 \(node 4\)"):
            src.read(SHORT_TIMEOUT_S / 3)
        assert src.read(TIMEOUT_S).counts is not None


def test_modbus_schedule_unplugs_the_port_for_a_while():
    protocol_armsim.install()
    steps = [FaultStep(0.05, "port_lost", duration_s=0.2)]
    line = modbus_encoders.SimModbusLine(ramp_motion, faults=steps)
    modbus_encoders.register_line("schedule", line)
    try:
        source = open_source(
            "serial", port="armsim://schedule", counts_per_rev=1 << 17, reconnect_interval_s=0.02
        )
        with source:
            with pytest.raises(PortLostError):
                for _ in range(10000):
                    source.read(SHORT_TIMEOUT_S / 3)
            assert len(source.read(TIMEOUT_S).counts) == 6
    finally:
        modbus_encoders.unregister_line("schedule")
        protocol_armsim.uninstall()
