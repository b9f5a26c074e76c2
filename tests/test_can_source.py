"""The CAN driver against six simulated CiA 406 nodes on python-can's virtual bus."""

import errno
import itertools
import re
import threading
import time

import can
import pytest
from encoder_helpers import (
    SHORT_TIMEOUT_S,
    TIMEOUT_S,
    PullableBus,
    WiredBus,
    assert_coherent_ramp,
    fresh_channel,
    no_leaks,  # noqa: F401 - autouse fixture
    pullable_interface,  # noqa: F401 - fixture
    ramp_motion,
    use_interface,
)

from armcal.drivers import EncoderStatus, open_source
from armcal.drivers.can_source import CanEncoderSource
from armcal.drivers.errors import (
    BusError,
    DriverInitError,
    DriverStateError,
    EncoderFaultError,
    EncoderTimeoutError,
    HostTimingError,
    LinkLostError,
)
from armcal.sim_fixtures.can_encoders import SimCanEncoders

CPR = 1 << 19


@pytest.fixture
def channel():
    return fresh_channel()


@pytest.fixture
def rig(channel, monkeypatch):
    """``start_sim(**kwargs)`` and ``connect(**kwargs)``: simulated nodes on the wire of
    ``channel`` (:class:`WiredBus`: they answer each SYNC in its window, however loaded the
    host, so the only faults are those a test makes) and the driver."""
    use_interface(monkeypatch, "wired", WiredBus)
    sims, sources = [], []

    def start_sim(**kwargs):
        sim = SimCanEncoders(ramp_motion, channel=channel, **kwargs)
        WiredBus.NODES[channel] = sim.start_on(can.Bus(interface="virtual", channel=channel))
        sims.append(sim)
        return sim

    def connect(**kwargs):
        kwargs.setdefault("sdo_timeout_s", SHORT_TIMEOUT_S)
        kwargs.setdefault("interface", "wired")
        sources.append(CanEncoderSource(channel=channel, **kwargs).open())
        return sources[-1]

    yield start_sim, connect
    for source in sources:
        source.close()
    for sim in sims:
        sim.stop()
    WiredBus.NODES.pop(channel, None)


def check(sample, sim):
    """The sample holds exactly what the six nodes sent for that one SYNC, converted."""
    assert sample.counts == sim.answers[sample.timestamp_s]
    assert_coherent_ramp(sample.angles_deg)


def read_until(source, predicate, limit_s=TIMEOUT_S):
    """Read samples until ``predicate(sample)``; every sample read is returned."""
    seen = []
    deadline = time.monotonic() + limit_s
    while time.monotonic() < deadline:
        seen.append(source.read(TIMEOUT_S))
        if predicate(seen[-1]):
            return seen
    raise AssertionError("condition not met")


def drain_until_raises(source, error_type, passing=()):
    """Read until ``error_type`` is raised; errors of the ``passing`` types are read past."""
    for _ in range(10000):
        try:
            source.read(SHORT_TIMEOUT_S)
        except passing:
            continue
    raise AssertionError(f"{error_type.__name__} not raised")


def kinds(sample):
    return [e.error for e in sample.events]


def test_samples_hold_the_positions_latched_at_one_sync(rig):
    start_sim, connect = rig
    sim = start_sim()
    source = connect(counts_per_rev=CPR)
    samples = [source.read(TIMEOUT_S) for _ in range(20)]
    for sample in samples:
        check(sample, sim)
        assert sample.status == (EncoderStatus.OK,) * 6 and not sample.events
    # Every SYNC after the first (never trusted: an answer in it may be to one from before).
    assert [s.sync_counter for s in samples] == list(range(2, 22))
    assert source.samples_lost == 1 and not source.events


def test_frames_the_driver_puts_on_the_bus(rig, channel):
    """Seen by a separate sniffer bus: SDO reads, addressed NMT start, SYNC with counter."""
    start_sim, connect = rig
    start_sim()
    with can.Bus(interface="virtual", channel=channel) as sniffer:
        source = connect(counts_per_rev=CPR, sync_rate_hz=200.0)
        frames = []
        while len([f for f in frames if f[0] == 0x080]) < 20:
            msg = sniffer.recv(TIMEOUT_S)
            frames.append((msg.arbitration_id, bytes(msg.data).hex(" "), msg.timestamp))
        source.close()
    sent = [(i, d) for i, d, _ in frames if i in (0x000, 0x080) or 0x601 <= i <= 0x606]
    assert sent[:2] == [(0x601, "40 01 60 00 00 00 00 00"), (0x601, "40 0b 65 00 00 00 00 00")]
    assert [(0x000, f"01 0{n}") for n in range(1, 7)] == [f for f in sent if f[0] == 0x000]
    syncs = [(d, t) for i, d, t in frames if i == 0x080]
    assert [d for d, _ in syncs] == [f"{c:02x}" for c in range(1, 21)]
    gaps = [b[1] - a[1] for a, b in itertools.pairwise(syncs)]
    assert min(gaps) >= 0.5 / 200.0  # never two SYNCs back to back


def test_resolution_and_serial_numbers_are_read_by_sdo(rig):
    start_sim, connect = rig
    resolutions = [CPR, CPR, CPR, 1 << 17, 1 << 17, 1 << 16]
    start_sim(counts_per_rev=resolutions, serial_numbers=[11, 12, 13, 14, 15, 16])
    source = connect()
    assert source.scaling.counts_per_rev == tuple(resolutions)
    assert source.serial_numbers == (11, 12, 13, 14, 15, 16)
    assert_coherent_ramp(source.read(TIMEOUT_S).angles_deg, tolerance_deg=0.02)


def test_configured_resolution_that_disagrees_refuses_to_connect(rig):
    start_sim, connect = rig
    start_sim()
    with pytest.raises(DriverInitError, match=r"joint 1 \(node 1\) reports 524288"):
        connect(counts_per_rev=4096)


def test_node_missing_at_connect_is_named(rig):
    start_sim, connect = rig
    start_sim(node_ids=(1, 2, 3, 4, 5))
    with pytest.raises(EncoderTimeoutError, match=r"joint 6 \(node 6\).*0x6001") as err:
        connect()
    assert (err.value.joint, err.value.node) == (6, 6)


def test_silent_node_times_out_naming_it_then_recovers(rig):
    start_sim, connect = rig
    sim = start_sim(node_ids=(1, 2, 3, 4, 5, 9))
    source = connect(counts_per_rev=CPR, node_ids=(1, 2, 3, 4, 5, 9))
    check(source.read(TIMEOUT_S), sim)
    sim.silence(9)
    with pytest.raises(EncoderTimeoutError, match=r"joint 6 \(node 9\)"):
        drain_until_raises(source, EncoderTimeoutError)
    sim.silence(9, False)
    sample = source.read(TIMEOUT_S)
    check(sample, sim)
    assert sample.status[5] & EncoderStatus.RECOVERED
    assert "EncoderTimeoutError" in kinds(sample)


def test_shuffled_tpdos_still_make_coherent_samples(rig):
    start_sim, connect = rig
    sim = start_sim()
    sim.shuffle = True
    source = connect(counts_per_rev=CPR)
    for _ in range(20):
        check(source.read(TIMEOUT_S), sim)


def test_dropped_tpdo_loses_that_pose_and_reports_it(rig):
    start_sim, connect = rig
    sim = start_sim()
    source = connect(counts_per_rev=CPR)
    source.read(TIMEOUT_S)
    sim.drop(3)
    # The event rides on the next sample read, which may be one queued before the drop (a
    # reader late on a loaded host); the first pose after it says joint 3 is back.
    seen = read_until(source, lambda s: s.status[2] & EncoderStatus.RECOVERED)
    for sample in seen:
        check(sample, sim)
    events = [e for s in seen for e in s.events]
    (event,) = {e.incident: e for e in events}.values()  # one incident (maybe ended too)
    assert (event.error, event.joint, event.node) == ("EncoderTimeoutError", 3, 3)
    assert (
        seen[-1].status
        == (EncoderStatus.OK,) * 2 + (EncoderStatus.RECOVERED,) + (EncoderStatus.OK,) * 3
    )
    assert source.samples_lost == 3  # the first window, the one it missed, the one after


def test_late_tpdo_is_never_mixed_into_a_pose(rig):
    start_sim, connect = rig
    sim = start_sim()
    source = connect(counts_per_rev=CPR)
    source.read(TIMEOUT_S)
    sim.late(2)
    seen = read_until(source, lambda s: "FrameError" in kinds(s))
    for sample in seen:
        check(sample, sim)
    late = [e for e in seen[-1].events if e.error == "FrameError"]
    assert late[0].joint == 2 and "[late]" in late[0].message
    assert source.samples_lost >= 2  # the window it missed and the one it answered twice


def all_six(sim, fault):
    """``fault(node)`` for the six nodes, at one SYNC."""
    with sim.at_one_sync():
        for node in sim.nodes:
            fault(node)


def test_every_answer_after_the_next_sync_is_host_timing_not_six_silent_encoders(rig):
    start_sim, connect = rig
    sim = start_sim()
    source = connect(counts_per_rev=CPR)
    check(source.read(TIMEOUT_S), sim)
    all_six(sim, sim.late)  # all six answers to one SYNC go out after the next: a late host
    seen = read_until(source, lambda s: any(e.kind == "host-timing" for e in s.events))
    for sample in seen:
        check(sample, sim)
    events = [e for s in seen for e in s.events]
    (timing,) = {e.incident: e for e in events if e.kind == "host-timing"}.values()
    assert timing.joint is None and "host was late" in timing.message
    assert timing.message.endswith("2 poses dropped")
    assert not [e for e in events if e.kind in ("silent", "late")]


def test_no_answer_for_a_few_syncs_from_every_encoder_is_host_timing_not_silence(rig):
    start_sim, connect = rig
    sim = start_sim()
    source = connect(counts_per_rev=CPR)
    check(source.read(TIMEOUT_S), sim)
    all_six(sim, lambda node: sim.drop(node, 3))  # three SYNCs unanswered, as a starved host
    seen = read_until(source, lambda s: any(e.kind == "host-timing" for e in s.events))
    events = [e for s in seen for e in s.events]
    (timing,) = {e.incident: e for e in events if e.kind == "host-timing"}.values()
    pattern = r"no encoder answered SYNCs \d+ to \d+, .*; 3 poses dropped"
    assert re.fullmatch(pattern, timing.message), timing.message
    assert not [e for e in events if e.kind in ("silent", "late")]


def test_a_reopened_source_continues_the_silence_of_the_one_it_replaces(rig):
    """A silence that outlasts a reopen (a reader gives the source up) is one incident."""
    start_sim, connect = rig
    sim = start_sim()
    first = connect(counts_per_rev=CPR)
    first.read(TIMEOUT_S)
    sim.silence(4)
    with pytest.raises(EncoderTimeoutError, match=r"joint 4 \(node 4\)"):
        drain_until_raises(first, EncoderTimeoutError)
    first.close()
    second = connect(counts_per_rev=CPR)
    second.continue_incidents(first)
    with pytest.raises(EncoderTimeoutError, match=r"joint 4 \(node 4\)"):
        drain_until_raises(second, EncoderTimeoutError)
    sim.silence(4, False)
    seen = read_until(second, lambda s: bool(s.events))
    (began,) = [e for e in first.events if e.kind == "silent"]
    ended = [(e.incident, e.end_s is not None) for e in seen[-1].events if e.kind == "silent"]
    assert ended == [(began.incident, True)]
    assert first.fault_counts["silent"] == 1 and second.fault_counts["silent"] == 0


def test_truncated_tpdo_is_a_frame_error_not_an_angle(rig):
    start_sim, connect = rig
    sim = start_sim()
    source = connect(counts_per_rev=CPR)
    source.read(TIMEOUT_S)
    sim.truncate(4)
    seen = read_until(source, lambda s: "FrameError" in kinds(s))
    for sample in seen:
        check(sample, sim)
    error = next(e for e in seen[-1].events if e.error == "FrameError")
    assert error.joint == 4 and "[length]" in error.message


def test_emcy_alarm_withholds_samples_until_reset(rig):
    start_sim, connect = rig
    sim = start_sim()
    source = connect(counts_per_rev=CPR)
    source.read(TIMEOUT_S)
    sim.alarm(2, error_code=0x4210, error_register=0x09)
    with pytest.raises(EncoderFaultError, match=r"joint 2 \(node 2\): EMCY 0x4210 \(temp") as err:
        drain_until_raises(source, EncoderFaultError)
    assert err.value.error_code == 0x4210
    sim.clear_alarm(2)
    sample = source.read(TIMEOUT_S)
    check(sample, sim)
    assert sample.status[1] & EncoderStatus.RECOVERED
    assert source.fault_counts["alarm"] >= 1


def test_rebooted_node_is_started_again(rig):
    start_sim, connect = rig
    sim = start_sim()
    source = connect(counts_per_rev=CPR)
    source.read(TIMEOUT_S)
    sim.reboot(5)
    seen = read_until(source, lambda s: any("rebooted" in e.message for e in s.events))
    for sample in seen:
        check(sample, sim)
    check(source.read(TIMEOUT_S), sim)


def test_late_heartbeat_is_flagged(rig):
    start_sim, connect = rig
    sim = start_sim(heartbeat_period_s=0.02)
    source = connect(counts_per_rev=CPR, heartbeat_timeout_s=0.1)
    source.read(TIMEOUT_S)
    sim.heartbeat_period_s = 0
    seen = read_until(source, lambda s: s.status[0] & EncoderStatus.HEARTBEAT_LATE)
    assert "no heartbeat" in " ".join(e.message for s in seen for e in s.events)
    check(seen[-1], sim)


def test_receive_thread_crash_is_raised_on_the_callers_thread(rig, monkeypatch):
    start_sim, connect = rig
    start_sim()
    source = connect(counts_per_rev=CPR)

    def explode(msg):
        raise RuntimeError("boom")

    monkeypatch.setattr(source, "_dispatch", explode)
    with pytest.raises(BusError, match="receive thread stopped") as err:
        drain_until_raises(source, BusError)
    assert isinstance(err.value.__cause__, RuntimeError) and err.value.permanent  # the marker
    assert source.fault_counts["bus"] == 1  # raised at once, not retried to the deadline
    with pytest.raises(BusError, match="receive thread stopped"):
        source.read(TIMEOUT_S)


def test_error_frame_becomes_a_bus_error_event(rig):
    start_sim, connect = rig
    start_sim()
    source = connect(counts_per_rev=CPR)
    # The virtual bus filters in Python and drops error frames, so hand one to the dispatcher.
    frame = can.Message(arbitration_id=0x004, data=bytes([0, 0x20, 0, 0, 0, 0, 0, 0]))
    frame.is_error_frame = True
    source._dispatch(frame)
    assert source.events[-1].error == "BusError" and "error passive" in source.events[-1].message


def test_no_sync_echo_is_explained(rig):
    start_sim, connect = rig
    start_sim()
    source = connect(counts_per_rev=CPR, sync_rate_hz=1.0)
    # A read ending soon after a SYNC (one a second) has no sample yet: read past those.
    with pytest.raises(BusError, match="SYNC is not coming back"):
        drain_until_raises(source, BusError, passing=(EncoderTimeoutError,))


def test_a_sync_thread_the_host_did_not_run_is_host_timing_not_wiring(rig):
    start_sim, connect = rig
    start_sim()
    source = connect(counts_per_rev=CPR)
    source.read(TIMEOUT_S)
    stalled = threading.Event()
    source._sync._task._send = lambda *frame: stalled.wait()  # as if never scheduled again
    try:
        with pytest.raises(HostTimingError, match="SYNC thread sent nothing"):
            drain_until_raises(source, HostTimingError)
    finally:
        stalled.set()


def test_life_cycle_checks_state_and_closes_twice(rig):
    start_sim, connect = rig
    start_sim()
    source = connect(counts_per_rev=CPR)
    assert len(list(itertools.islice(source.stream(TIMEOUT_S), 3))) == 3
    source.close()
    source.close()
    with pytest.raises(DriverStateError):
        source.read(TIMEOUT_S)
    with pytest.raises(DriverStateError):
        next(source.stream())


def test_unavailable_interface_is_an_init_error():
    with pytest.raises(DriverInitError, match="no-such-interface"):
        open_source("can", interface="no-such-interface", channel="x", counts_per_rev=CPR)


@pytest.mark.parametrize("code", [errno.ENODEV, errno.ENETDOWN], ids=["deleted", "down"])
@pytest.mark.usefixtures("pullable_interface")
def test_a_pulled_adapter_is_one_incident_and_the_bus_comes_back(rig, channel, code):
    # The nodes are on the wire, beyond the adapter: they hear nothing while it is pulled.
    start_sim, connect = rig
    sim = start_sim()
    source = connect(interface="pullable", sync_rate_hz=100, counts_per_rev=CPR)
    check(source.read(TIMEOUT_S), sim)
    pulled_wall_s = time.time()
    PullableBus.PULLED[channel] = code
    pulled_s = time.monotonic()
    raised: list[LinkLostError] = []
    while time.monotonic() - pulled_s < 1.5:  # reads fail, each the same incident
        try:
            sample = source.read(SHORT_TIMEOUT_S)
        except LinkLostError as err:
            raised.append(err)
            continue
        # Only a pose latched before the pull, read late (a loaded host), comes now.
        assert not raised and sample.timestamp_s <= pulled_wall_s, sample
    word = "gone" if code == errno.ENODEV else "down or gone"
    assert str(raised[0]).startswith(f"bus lost: {channel} {word}")
    del PullableBus.PULLED[channel]
    seen = read_until(source, lambda s: any(e.end_s for e in s.events), 3 * TIMEOUT_S)
    back = [e for e in seen[-1].events if e.kind == "lost"]
    assert len(back) == 1 and back[0].message.startswith("bus back after")
    assert back[0].end_s - back[0].start_s >= 1.5
    check(seen[-1], sim)  # exact angles again, from one SYNC
    assert all(not s.events for s in seen[:-1])
    assert source.fault_counts["lost"] == 1  # one incident, however many reads failed
    assert not {"bus", "open", "silent", "late"} & set(source.fault_counts)
    for _ in range(20):
        check(source.read(TIMEOUT_S), sim)


def test_bus_off_is_a_lost_bus_that_comes_back(rig):
    start_sim, connect = rig
    sim = start_sim()
    source = connect(counts_per_rev=CPR)
    check(source.read(TIMEOUT_S), sim)
    # The virtual bus filters in Python and drops error frames, so hand one to the dispatcher.
    source._dispatch(can.Message(arbitration_id=0x040, data=bytes(8), is_error_frame=True))
    lost = source.events[-1]
    assert lost.error == "LinkLostError" and lost.message.startswith("bus lost: ")
    assert "bus-off" in lost.message
    seen = read_until(source, lambda s: any(e.kind == "lost" for e in s.events))
    assert seen[-1].events[-1].message.startswith("bus back after")
    check(seen[-1], sim)


def _feed(source: CanEncoderSource, frames) -> list:
    """Hand ``frames`` to the driver's receive side in bus order, as its thread would, and
    return the samples it would deliver. ``("sync", counter)`` or ``(node, counts)``."""
    from armcal.drivers import canopen_codec as co

    for t, (who, value) in enumerate(frames):
        if who == "sync":
            cob_id, data = co.sync(value)
        else:
            cob_id, data = co.position_tpdo(who, value)
        source._dispatch(can.Message(arbitration_id=cob_id, data=data, timestamp=t * 1e-3))
    samples = []
    while not source._samples.empty():
        samples.append(source._samples.get_nowait())
    return samples


def _answers(counts: int, nodes=range(1, 7)) -> list:
    return [(node, counts) for node in nodes]


@pytest.mark.parametrize(
    "frames",
    [
        # The first SYNC after a reopen, answered by node 5 with a position latched at a SYNC
        # from before it (its answer held up on the bus or in the adapter), then by the others.
        [
            ("sync", 1),
            (5, 100),
            *_answers(1000, [1, 2, 3, 4, 6]),
            ("sync", 2),
            *_answers(1001),
            ("sync", 3),
        ],
        # The simulator's first SYNCs after a pause: its answer to SYNC 1 straddles SYNC 2
        # (joints 5 and 6 go out after it), and its answer to SYNC 2 straddles SYNC 3 the same way.
        [
            ("sync", 1),
            *_answers(1000, [1, 2, 3, 4]),
            ("sync", 2),
            *_answers(1000, [5, 6]),
            *_answers(1001, [1, 2, 3, 4]),
            ("sync", 3),
            *_answers(1001, [5, 6]),
            *_answers(1002),
            ("sync", 4),
            *_answers(1003),
            ("sync", 5),
            *_answers(1004),
            ("sync", 6),
        ],
    ],
    ids=["answer-from-before-the-reopen", "straddled-first-syncs"],
)
def test_no_window_after_a_reopen_mixes_two_syncs(frames, request):
    # A fresh source is in the state a reopen leaves (_reopen_bus: fresh assembler, not settled).
    source = CanEncoderSource(interface="virtual", channel=fresh_channel(), counts_per_rev=CPR)
    samples = _feed(source, frames)
    for sample in samples:
        assert len(set(sample.counts)) == 1, f"mixed pose delivered: {sample.counts}"
    # Poses flow again once no node's answer can be to an earlier SYNC.
    again = {"answer-from-before-the-reopen": [1001], "straddled-first-syncs": [1003, 1004]}
    assert [s.counts for s in samples] == [(c,) * 6 for c in again[request.node.callspec.id]]


def test_a_window_after_one_a_node_missed_is_not_delivered():
    """Steady state too: joints 5 and 6 answer SYNC 3 after SYNC 4; the window of SYNC 4 then
    holds one frame from each node but two instants."""
    source = CanEncoderSource(interface="virtual", channel=fresh_channel(), counts_per_rev=CPR)
    frames = [("sync", 1), *_answers(1), ("sync", 2), *_answers(2), ("sync", 3)]
    frames += [*_answers(3, [1, 2, 3, 4]), ("sync", 4), *_answers(3, [5, 6])]
    frames += [*_answers(4, [1, 2, 3, 4]), ("sync", 5), *_answers(4, [5, 6]), *_answers(5)]
    frames += [("sync", 6), *_answers(6), ("sync", 7), *_answers(7), ("sync", 8)]
    samples = _feed(source, frames)
    assert [s.counts for s in samples] == [(2,) * 6, (6,) * 6, (7,) * 6]


@pytest.mark.parametrize(
    ("unanswered", "message"),
    [
        (
            1,
            "no encoder answered SYNC 3, then they answered again: that SYNC was lost or the host "
            "was late, not the encoders; pose dropped",
        ),
        (
            3,
            "no encoder answered SYNCs 3 to 5, then they answered again: those SYNCs were lost "
            "or the host was late, not the encoders; 3 poses dropped",
        ),
    ],
)
def test_syncs_no_encoder_answered_are_one_host_timing_incident(unanswered, message):
    source = CanEncoderSource(interface="virtual", channel=fresh_channel(), counts_per_rev=CPR)
    frames = [("sync", 1), *_answers(1), ("sync", 2), *_answers(2)]
    frames += [("sync", 3 + i) for i in range(unanswered)]
    frames += [("sync", 3 + unanswered), *_answers(9), ("sync", 4 + unanswered)]
    samples = _feed(source, frames)
    assert [(e.kind, e.joint, e.message) for e in source.events] == [("host-timing", None, message)]
    assert [s.counts for s in samples] == [(2,) * 6, (9,) * 6]
    assert source.samples_lost == 1 + unanswered  # the first window, untrusted, and the gap


def test_a_pose_is_timed_when_its_sync_was_received_not_when_it_was_read():
    """A loaded host reads frames late; the pose keeps the SYNC's receive time (the kernel's on
    SocketCAN), so a pose read after a pull is not taken for one from the outage."""
    source = CanEncoderSource(interface="virtual", channel=fresh_channel(), counts_per_rev=CPR)
    frames = [("sync", 1), *_answers(1), ("sync", 2), *_answers(2), ("sync", 3)]
    (sample,) = _feed(source, frames)  # received at 1 ms a frame, in 1970: read long after
    assert (sample.counts, sample.timestamp_s, sample.sync_counter) == ((2,) * 6, 7e-3, 2)
