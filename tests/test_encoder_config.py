"""The [encoders] TOML section, per-joint settings, counts to degrees and the backend registry."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import armcal.drivers
from armcal.base.errors import ConfigError, DataFileError
from armcal.drivers.config import joint_ids, joint_scaling, load_config, parse_section
from armcal.drivers.errors import DriverInitError

EXAMPLES = Path(armcal.drivers.__file__).parent / "examples"


def test_counts_to_degrees_with_direction_offset_and_wrap():
    scaling = joint_scaling(
        [4096, 4096, 1 << 19, 1 << 19, 360, 360], [1, -1, 1, -1, 1, 1], [0, 0, 90, 0, 0, -10]
    )
    counts = [1024, 1024, 1 << 18, 1 << 17, 359, 10 + 360]
    np.testing.assert_allclose(scaling.to_degrees(counts), [90, -90, -90, -90, -1, 0])


def test_one_value_or_six():
    assert joint_scaling(1000).counts_per_rev == (1000,) * 6
    with pytest.raises(ConfigError, match="one value or 6"):
        joint_scaling([1000, 1000])
    with pytest.raises(ConfigError, match=r"\+1 or -1"):
        joint_scaling(1000, direction=2)
    with pytest.raises(ConfigError, match=r"in 2\.\.2\*\*32"):
        joint_scaling(0)
    with pytest.raises(ConfigError, match="numbers"):
        joint_scaling(1000, offset_deg="90")


def test_ids_distinct_and_in_range():
    assert joint_ids("node_ids", range(1, 7), 1, 127) == (1, 2, 3, 4, 5, 6)
    with pytest.raises(ConfigError, match="distinct"):
        joint_ids("node_ids", [1, 1, 2, 3, 4, 5], 1, 127)
    with pytest.raises(ConfigError, match=r"1\.\.127"):
        joint_ids("node_ids", [1, 2, 3, 4, 5, 128], 1, 127)


@pytest.mark.parametrize("name", ["arm-can.toml", "arm-modbus.toml"])
def test_example_files_load_and_construct(name):
    backend, kwargs = load_config(EXAMPLES / name)
    source = armcal.drivers.source_class(backend)(**kwargs)  # validates, does not open
    assert not source.is_open
    assert source.scaling.direction == (1, -1, -1, 1, -1, 1)


def test_can_section_passes_bus_options_through():
    backend, kwargs = load_config(EXAMPLES / "arm-can.toml")
    assert backend == "can" and kwargs["bitrate"] == 1_000_000 and kwargs["channel"] == "can0"


def test_section_errors_name_the_key(tmp_path):
    with pytest.raises(ConfigError, match=r"unknown key.*baud_rate"):
        parse_section({"transport": "serial", "serial": {"baud_rate": 9600}})
    with pytest.raises(ConfigError, match="transport must be"):
        parse_section({"transport": "usb"})
    bad = tmp_path / "bad.toml"
    bad.write_text("[encoders]\ntransport = 'can'\ncount_per_rev = 3\n")
    with pytest.raises(ConfigError, match=r"bad.toml: unknown key.*count_per_rev"):
        load_config(bad)
    bad.write_text("[arm]\n")
    with pytest.raises(DataFileError, match=r"no \[encoders\] section"):
        load_config(bad)
    bad.write_text("[encoders\n")
    with pytest.raises(DataFileError, match="not valid TOML"):
        load_config(bad)
    with pytest.raises(DataFileError, match="no such file"):
        load_config(tmp_path / "missing.toml")


def test_unknown_backend_lists_the_valid_ones():
    with pytest.raises(DriverInitError, match="unknown encoder backend 'usb'; valid: can, serial"):
        armcal.drivers.open_source("usb")


def test_importing_drivers_does_not_import_can_or_serial():
    code = (
        "import sys, armcal.drivers, armcal.drivers.config, armcal.drivers.canopen_codec, "
        "armcal.drivers.modbus_codec; print('can' in sys.modules, 'serial' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]
