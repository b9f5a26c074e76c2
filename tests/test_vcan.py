"""The CAN driver on a real kernel socket: SocketCAN ``vcan0`` (natively or in the UML guest).

Only what needs the kernel runs here: the driver against the simulated nodes with SYNC from
the kernel's broadcast manager, kernel filters really filtering, and an error frame. With
``ARMCAL_REQUIRE_VCAN=1`` (CI) a missing interface fails the suite instead of skipping it.
``ARMCAL_TEST_CAN`` names another interface (a real ``can0`` with encoders on it, say).
"""

import itertools
import os
import socket

import can
import pytest
from encoder_helpers import (  # noqa: F401 - autouse fixture
    TIMEOUT_S,
    assert_coherent_ramp,
    no_leaks,
    ramp_motion,
)

from armcal.drivers import open_source
from armcal.drivers.can_source import CanEncoderSource
from armcal.sim_fixtures.can_encoders import SimCanEncoders

pytestmark = pytest.mark.vcan

CHANNEL = os.environ.get("ARMCAL_TEST_CAN", "vcan0")
CPR = 1 << 19


@pytest.fixture(scope="module", autouse=True)
def kernel_can():
    """Fail (CI) or skip (elsewhere) when the kernel has no ``CHANNEL``."""
    try:
        with socket.socket(socket.PF_CAN, socket.SOCK_RAW, socket.CAN_RAW) as s:
            s.bind((CHANNEL,))
    except (OSError, AttributeError) as err:
        message = f"no SocketCAN interface {CHANNEL}: {err}"
        if os.environ.get("ARMCAL_REQUIRE_VCAN") == "1":
            pytest.fail(message)
        pytest.skip(message)


@pytest.fixture
def sim():
    with SimCanEncoders(ramp_motion, interface="socketcan", channel=CHANNEL) as nodes:
        yield nodes


def test_driver_reads_coherent_poses_over_the_kernel(sim):
    # 50 Hz: the guest has one slow CPU and the nodes are Python threads of this process.
    with open_source("can", interface="socketcan", channel=CHANNEL, sync_rate_hz=50) as source:
        assert source.scaling.counts_per_rev == (CPR,) * 6  # read by SDO over the socket
        samples = [source.read(TIMEOUT_S) for _ in range(30)]
    for sample in samples:
        assert_coherent_ramp(sample.angles_deg)
    counters = [s.sync_counter for s in samples]
    # Every SYNC is either a delivered pose or counted as lost (a late simulated answer).
    assert sum((b - a - 1) % 240 for a, b in itertools.pairwise(counters)) <= source.samples_lost


def test_kernel_filters_drop_other_frames_before_python():
    filters = CanEncoderSource(channel=CHANNEL)._kernel_filters()
    with (
        can.Bus(interface="socketcan", channel=CHANNEL, can_filters=filters) as rx,
        can.Bus(interface="socketcan", channel=CHANNEL) as tx,
    ):
        for cob_id in (0x123, 0x187, 0x707, 0x181, 0x7FF):
            tx.send(can.Message(arbitration_id=cob_id, data=b"\0\0\0\0", is_extended_id=False))
        # _recv_internal is below python-can's own software filtering: what it returns
        # came through the kernel's filter.
        msg, already_filtered = rx._recv_internal(TIMEOUT_S)
        assert already_filtered and msg.arbitration_id == 0x181
        assert rx._recv_internal(0.05)[0] is None


def test_bus_off_error_frame_is_reported(sim):
    with open_source("can", interface="socketcan", channel=CHANNEL, counts_per_rev=CPR) as source:
        source.read(TIMEOUT_S)
        sim.error_frame(bus_off=True)
        for _ in range(1000):
            sample = source.read(TIMEOUT_S)
            if any(e.error == "BusError" for e in sample.events):
                break
        event = next(e for e in sample.events if e.error == "BusError")
        assert "bus-off" in event.message
        assert_coherent_ramp(source.read(TIMEOUT_S).angles_deg)


def test_the_simulated_device_uses_vcan_where_it_exists():
    from armcal.sim_fixtures.device import SimulatedDevice

    with SimulatedDevice("can", channel=CHANNEL) as device:
        assert device.driver_kwargs == {"interface": "socketcan", "channel": CHANNEL}
        with open_source(device.backend, **device.driver_kwargs, sync_rate_hz=50) as source:
            samples = [source.read(TIMEOUT_S) for _ in range(20)]
    assert len(samples) == 20 and source.scaling.counts_per_rev == (CPR,) * 6
