"""``armcal encoders --scan`` and ``--commission`` through the command line, against encoders
written from CiA 301/406 (``tests/cia_nodes.py``, on canopen's SDO server) on python-can's
virtual bus, and a Modbus scan of the simulated line."""

from __future__ import annotations

import io
import json
import tomllib

import numpy as np
import pytest
from canopen.sdo import SdoAbortedError
from cia_nodes import (
    ABORT_DEVICE_STATE,
    CPR,
    POSITION_ENTRY,
    CiaBus,
    Shipped,
    position,
    six_encoders,
)
from encoder_helpers import fresh_channel, no_leaks  # noqa: F401 - autouse

from armcal import cli
from armcal.drivers import canopen_codec as co
from armcal.drivers.can_source import open_bus
from armcal.drivers.scan import SdoRounds
from armcal.sim_fixtures import protocol_armsim
from armcal.sim_fixtures.modbus_encoders import SimModbusLine, register_line, unregister_line

IDS = [3, 7, 12, 20, 21, 22]


@pytest.fixture
def channel():
    return fresh_channel()


def can_args(channel: str) -> list[str]:
    return ["encoders", "--transport", "can", "--interface", "virtual", "--channel", channel]


def assert_exact(sample: dict, node_ids) -> None:
    """Every joint's counts are what its node latched at the sample's SYNC, the angle exact."""
    counter = sample["sync_counter"]
    expected = [position(counter, n) for n in node_ids]
    assert sample["counts"] == expected
    angles = (np.array(expected) * 360.0 / CPR + 180.0) % 360.0 - 180.0
    np.testing.assert_allclose(sample["angles_deg"], angles, atol=1e-6)


def test_scan_finds_unconfigured_nodes_and_writes_a_config_that_reads_them(
    channel, tmp_path, capsys
):
    config = tmp_path / "arm.toml"
    with six_encoders("virtual", channel, IDS):
        assert cli.main([*can_args(channel), "--scan", "--write-config", str(config)]) == 0
        out = capsys.readouterr().out
        for node in IDS:
            assert f"node {node:3d}" in out and f"serial number 0x650B {1000 + node}" in out
        assert f"resolution {CPR} counts/rev" in out
        assert "gaps: no answer from 4-6, 8-11, 13-19" in out
        assert "six suitable: 3, 7, 12, 20, 21, 22" in out
        doc = tomllib.loads(config.read_text())
        assert doc["encoders"]["can"]["node_ids"] == IDS
        assert cli.main(["encoders", "--config", str(config), "--once", "--json"]) == 0
        assert_exact(json.loads(capsys.readouterr().out), IDS)


def test_scan_json_says_what_is_wrong_and_refuses_to_write(channel, tmp_path, capsys):
    config = tmp_path / "arm.toml"
    with six_encoders("virtual", channel, IDS, tpdo_type=254):
        argv = [*can_args(channel), "--scan", "--json", "--write-config", str(config)]
        assert cli.main(argv) == 2
    captured = capsys.readouterr()
    scan = json.loads(captured.out)
    assert [n["node"] for n in scan["nodes"]] == IDS
    for node in scan["nodes"]:
        assert not node["suitable"] and node["tpdo1_type"] == 254
        assert node["problems"] == [
            "TPDO1 transmission type 254 (event-driven), armcal needs 1 (every SYNC)"
        ]
        assert node["serial_number"] == 1000 + node["node"] and node["resolution"] == CPR
        assert node["nmt_state"] == "pre-operational"
    assert scan["verdict"] == ["0 suitable nodes of 6 found; armcal needs 6"]
    assert "nothing written" in captured.err and not config.exists()


def test_scan_names_duplicates_and_gaps(channel, capsys):
    with (
        CiaBus("virtual", channel, {n: Shipped(serial=n) for n in (1, 2, 4, 5, 6)}),
        CiaBus("virtual", channel, {6: Shipped(serial=99)}),  # a second node 6
    ):
        assert cli.main([*can_args(channel), "--scan", "--json"]) == 0
    scan = json.loads(capsys.readouterr().out)
    assert scan["duplicates"] == [6] and scan["gaps"] == [3]
    node6 = next(n for n in scan["nodes"] if n["node"] == 6)
    assert node6["answers"] == 2 and "2 devices answer as node 6" in node6["problems"][0]
    assert scan["verdict"] == [
        "4 suitable nodes of 5 found; armcal needs 6",
        "IDs answered by more than one device: 6",
    ]


def test_an_empty_bus_is_no_hardware(channel, capsys):
    with open_bus("virtual", channel):  # someone on the bus, nobody answering
        assert cli.main([*can_args(channel), "--scan"]) == 3
    assert "no node answered" in capsys.readouterr().out


def test_the_test_nodes_enforce_the_pdo_rules(channel):
    """The mapping may change only while TPDO1 is invalid: our SDO client reports the abort
    with its CiA 301 meaning (the commissioning relies on that order)."""
    with six_encoders("virtual", channel, IDS), open_bus("virtual", channel) as bus:
        rounds = SdoRounds(bus)
        (outcome,) = rounds.round({3: (co.OD_TPDO1_MAPPING, 0, b"\0")})[3]
        assert isinstance(outcome, co.SdoAbort) and outcome.abort_code == ABORT_DEVICE_STATE
        assert "because of the present device state" in str(outcome)


def test_commission_event_driven_nodes_then_read_exact_angles(channel, tmp_path, capsys):
    with six_encoders("virtual", channel, IDS, tpdo_type=254, heartbeat_ms=0) as nodes:
        assert cli.main([*can_args(channel), "--commission", "--yes"]) == 0
        out = capsys.readouterr().out
        assert "node 3 (serial 1003): TPDO1 COB-ID 0x00000183 -> 0x00000183, type 254 -> 1" in out
        assert out.count("commissioned and stored") == 6
        for encoder in nodes.encoders.values():
            assert encoder.stores == 1
            encoder.boot()  # power cycled: what was stored comes back
            assert encoder.raw(0x1800, 2) == 1 and encoder.raw(0x1A00, 0) == 1
            assert encoder.raw(0x1A00, 1) == POSITION_ENTRY and encoder.raw(0x1017) == 1000
        config = tmp_path / "arm.toml"
        assert cli.main([*can_args(channel), "--scan", "--write-config", str(config)]) == 0
        capsys.readouterr()
        assert cli.main(["encoders", "--config", str(config), "--once", "--json"]) == 0
        assert_exact(json.loads(capsys.readouterr().out), IDS)


def test_a_refusing_node_is_named_with_its_step_and_the_abort(channel, capsys):
    with six_encoders("virtual", channel, IDS, tpdo_type=254) as nodes:

        def no_store(*, index: int, **_: object) -> None:
            if index == 0x1010:
                raise SdoAbortedError(0x08000021)

        nodes.encoders[20].node.add_write_callback(no_store)
        assert cli.main([*can_args(channel), "--commission", "--yes"]) == 3
    out = capsys.readouterr().out
    assert out.count("commissioned and stored") == 5
    assert (
        'node 20: REFUSED store ("save") (0x1010:1 = 0x65766173): SDO abort 0x08000021 (data '
        "cannot be transferred or stored to the application because of local control); steps "
        "done: invalidate TPDO1, transmission type every SYNC" in out
    )


def test_commission_asks_first(channel, capsys, monkeypatch):
    monkeypatch.setattr("sys.stdin", io.StringIO("n\n"))
    with six_encoders("virtual", channel, IDS, tpdo_type=254) as nodes:
        assert cli.main([*can_args(channel), "--commission"]) == 2
        assert all(e.raw(0x1800, 2) == 254 and not e.stores for e in nodes.encoders.values())
    captured = capsys.readouterr()
    assert "commission 6 node(s)? [y/N]" in captured.out and "nothing written" in captured.err


@pytest.fixture
def modbus_line():
    protocol_armsim.install()
    register_line("scan", SimModbusLine(lambda t: np.zeros(6), addresses=(2, 4, 9, 10, 11, 30)))
    yield "armsim://scan"
    unregister_line("scan")
    protocol_armsim.uninstall()


def test_modbus_scan_finds_the_addresses_and_writes_a_config(modbus_line, tmp_path, capsys):
    config = tmp_path / "arm.toml"
    argv = ["encoders", "--transport", "serial", "--port", modbus_line, "--counts-per-rev"]
    argv += ["131072", "--scan", "--json", "--write-config", str(config)]
    assert cli.main(argv) == 0
    scan = json.loads(capsys.readouterr().out)
    assert [d["address"] for d in scan["devices"]] == [2, 4, 9, 10, 11, 30]
    assert all(d["suitable"] and d["position"] == 0 for d in scan["devices"])
    assert scan["gaps"][:3] == [3, 5, 6]
    assert tomllib.loads(config.read_text())["encoders"]["serial"]["addresses"] == [
        2,
        4,
        9,
        10,
        11,
        30,
    ]


def test_set_node_id_by_lss_then_the_scan_finds_it_there(channel, capsys):
    with CiaBus("virtual", channel, {5: Shipped(serial=4242)}) as nodes:
        assert cli.main([*can_args(channel), "--set-node-id", "9", "--yes"]) == 0
        assert "node-ID 5 -> 9: stored; the encoder booted as node 9" in capsys.readouterr().out
        assert list(nodes.encoders) == [9]
        assert cli.main([*can_args(channel), "--scan", "--json"]) == 0
    (node,) = json.loads(capsys.readouterr().out)["nodes"]
    assert (node["node"], node["serial_number"]) == (9, 4242)


def test_set_node_id_refuses_with_two_encoders_on_the_bus(channel, capsys):
    with CiaBus("virtual", channel, {5: Shipped(serial=1), 6: Shipped(serial=2)}) as nodes:
        assert cli.main([*can_args(channel), "--set-node-id", "9", "--yes"]) == 3
        assert sorted(nodes.encoders) == [5, 6]  # nobody renumbered
    err = capsys.readouterr().err
    assert "2 devices answered inquire node-ID: leave one encoder alone on the bus" in err
