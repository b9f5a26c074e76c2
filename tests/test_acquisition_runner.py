"""The headless runner with a scripted encoder source: faults, reopening, Ctrl-C, requests."""

from __future__ import annotations

import itertools
import threading
import time

import numpy as np
from capture_helpers import ScriptedSource, sample, seats_fixture, visits  # noqa: F401 - fixture

from armcal.acquisition.capture import CaptureMachine, CaptureSettings, CaptureState
from armcal.acquisition.capture_events import EventKind
from armcal.acquisition.journal import Journal, read_journal
from armcal.acquisition.runner import AcquisitionRunner
from armcal.drivers.errors import BusError, DriverInitError, EncoderFaultError, EncoderTimeoutError


def make_runner(tmp_path, profile, script, *, opener=None, auto=True, per_seat=3, watch=None, **kw):
    settings = CaptureSettings(seats=("A",), poses_per_seat=per_seat, hold_s=0.2, auto_seat=auto)
    journal = Journal.open(tmp_path / "session.json", settings, profile.name, "scripted")
    machine = CaptureMachine(settings, profile.nominal, poses=journal.poses)
    shown = []
    script = iter(script)
    opens = []

    def open_source():
        opens.append(1)
        if opener is not None:
            opener(len(opens))
        return ScriptedSource(script).open()

    def progress(snapshot, events):
        shown.append((snapshot, list(events)))
        if watch is not None:
            watch(runner, snapshot, events)

    runner = AcquisitionRunner(
        open_source,
        machine,
        journal,
        progress=progress,
        read_timeout_s=0.0,
        reopen_interval_s=0.0,
        **kw,
    )
    return runner, shown, opens


def events_of(shown):
    return [e for _, events in shown for e in events]


def test_read_faults_are_counted_once_shown_once_and_the_run_completes(tmp_path, profile, seats):
    samples = list(visits(seats["A"][:3]))
    timeouts = [EncoderTimeoutError("joint 4 (node 4) silent", joint=4, node=4) for _ in "12"]
    script = [*samples[:40], *timeouts, *samples[40:60], timeouts[0], *samples[60:]]
    runner, shown, _ = make_runner(tmp_path, profile, script)
    result = runner.run()
    # two reads in a row raising it are one incident; after good samples it is a new one
    assert result.complete and result.poses == 3 and result.faults == 2
    faults = [e for e in events_of(shown) if e.kind is EventKind.FAULT]
    assert [e.message for e in faults] == ["fault: joint 4 (node 4) silent"]  # within 2 s
    saved = read_journal(tmp_path / "session.json")
    assert len(saved.poses) == 3 and saved.fault_counts == {"silent": 2}
    assert len(saved.faults) == 2 and all(f.end_s is not None for f in saved.faults)
    assert shown[-1][0].state is CaptureState.DONE


def test_an_incident_spanning_100_polls_counts_once_everywhere(tmp_path, profile, seats):
    samples = list(visits(seats["A"][:3]))
    alarm = [EncoderFaultError("joint 2 alarm bits 0x0001", joint=2, node=2) for _ in range(100)]
    script = [*samples[:40], *alarm, *samples[40:]]
    runner, shown, _ = make_runner(tmp_path, profile, script)
    sources = []
    opener = runner._reader._open_source
    runner._reader._open_source = lambda: sources.append(opener()) or sources[-1]
    result = runner.run()
    assert result.complete and result.faults == 1  # runner
    (source,) = sources
    assert source.fault_counts == {"alarm": 1}  # source
    assert len({e.incident for e in source.events}) == 1
    saved = read_journal(tmp_path / "session.json")
    assert saved.fault_counts == {"alarm": 1} and len(saved.faults) == 1  # journal
    (incident,) = saved.faults
    assert incident.joint == 2 and incident.end_s is not None and incident.end_s > incident.start_s
    assert runner.machine.faults == 1  # the capture screen's count
    assert sum(e.kind is EventKind.FAULT for e in events_of(shown)) == 1


def test_a_silence_through_reopens_is_one_incident_everywhere(tmp_path, profile, seats):
    samples = list(visits(seats["A"][:3]))
    silent = [EncoderTimeoutError("joint 4 (node 4) silent", joint=4, node=4) for _ in "123"]
    script = [*samples[:40], *silent, *samples[40:]]  # each failed read gives the source up
    runner, shown, opens = make_runner(tmp_path, profile, script, reopen_after_s=0.0)
    result = runner.run()
    assert result.complete and result.reopened == 3 and len(opens) == 4
    assert result.faults == 1 and runner.machine.faults == 1
    assert sum(e.kind is EventKind.FAULT for e in events_of(shown)) == 1
    saved = read_journal(tmp_path / "session.json")
    assert saved.fault_counts == {"silent": 1}
    (incident,) = saved.faults
    assert incident.end_s is not None  # ended by the last reopened source's first sample


def test_a_stuck_fault_reopens_the_source(tmp_path, profile, seats):
    samples = list(visits(seats["A"][:3]))
    dead = BusError("CAN receive thread stopped")
    dead.permanent = True

    def opener(n):
        if n in (2, 3):
            raise DriverInitError("no such channel")

    script = [*samples[:30], dead, *samples[30:]]
    runner, shown, opens = make_runner(tmp_path, profile, script, opener=opener)
    result = runner.run()
    assert result.complete and result.reopened == 1 and len(opens) == 4
    messages = [e.message for e in events_of(shown) if e.kind is EventKind.FAULT]
    assert messages == ["fault: CAN receive thread stopped", "fault: no such channel"]
    assert read_journal(tmp_path / "session.json").fault_counts == {"bus": 1, "open": 1}


def test_ctrl_c_keeps_the_journal_and_a_new_run_resumes(tmp_path, profile, seats):
    samples = list(visits(seats["A"][:5]))
    runner, _, _ = make_runner(tmp_path, profile, [*samples[:110], KeyboardInterrupt()])
    result = runner.run()
    assert result.interrupted and not result.complete and result.poses == 2
    assert len(read_journal(tmp_path / "session.json").poses) == 2
    rest = list(visits(seats["A"][:5], t0_s=2000.0))
    runner, shown, _ = make_runner(tmp_path, profile, rest, per_seat=4)
    assert runner.machine.counts() == {"A": 2}
    result = runner.run()
    assert result.complete and result.poses == 4 and result.duplicates == 2
    saved = read_journal(tmp_path / "session.json")
    assert [r["poses_before"] for r in saved.runs] == [0, 2] and len(saved.duplicates) == 2
    assert "seat the probe in A (2/4 captured)" in events_of(shown)[0].message


def test_requests_from_another_thread_reach_the_machine(tmp_path, profile, seats):
    samples = itertools.chain(visits(seats["A"][:3]), itertools.repeat(sample(0.0, seats["A"][0])))
    runner, shown, _ = make_runner(tmp_path, profile, samples, auto=False)

    operator = threading.Thread(target=runner.confirm_seat)
    operator.start()
    operator.join()
    result = runner.run()
    assert result.complete
    kinds = [e.kind for e in events_of(shown)]
    assert kinds[0] is EventKind.PROMPT and EventKind.CAPTURED in kinds


def test_stop_ends_the_run(tmp_path, profile, seats):
    runner, _, _ = make_runner(tmp_path, profile, itertools.repeat(sample(0.0, seats["A"][0])))
    runner.stop()
    result = runner.run()
    assert not result.complete and not result.interrupted and result.poses == 0


def test_give_up_rule_reopens_on_a_permanent_fault_a_closed_source_or_a_long_failure():
    from armcal.acquisition.giveup import GiveUpRule
    from armcal.drivers.errors import DriverStateError, EncoderTimeoutError

    rule = GiveUpRule(reopen_after_s=3.0)
    transient = EncoderTimeoutError("joint 2 (node 2) silent")
    assert not rule.failed(transient, now_s=0.0)
    assert not rule.failed(transient, now_s=0.1)  # the same object again is no longer a signal
    permanent = BusError("CAN receive thread stopped")
    permanent.permanent = True
    assert rule.failed(permanent, now_s=0.2)  # the marker: retrying cannot help
    rule.reset()
    assert not rule.failed(EncoderTimeoutError("a"), now_s=10.0)
    assert not rule.failed(EncoderTimeoutError("b"), now_s=12.9)
    assert rule.failed(EncoderTimeoutError("c"), now_s=13.0)  # failing for 3 s
    rule.reset()
    assert rule.failed(DriverStateError("closed"), now_s=20.0)


def test_an_undone_pose_is_journaled_and_a_resumed_session_does_not_bring_it_back(
    tmp_path, profile, seats
):
    samples = list(visits(seats["A"][:2]))
    undo_after_two = itertools.chain(samples, itertools.repeat(sample(0.0, seats["A"][1])))

    def undo_then_stop(runner, progress, events):
        if any(e.kind is EventKind.CAPTURED for e in events) and progress.counts["A"] == 2:
            runner.undo_last()
        if any(e.kind is EventKind.UNDONE for e in events):
            runner.stop()

    runner, _, _ = make_runner(tmp_path, profile, undo_after_two, watch=undo_then_stop)
    result = runner.run()
    assert result.poses == 1 and not result.complete
    saved = read_journal(tmp_path / "session.json")
    assert len(saved.poses) == 1 and len(saved.undone) == 1
    np.testing.assert_allclose(saved.undone[0].readings_deg, seats["A"][1], atol=1e-9)
    resumed, _, _ = make_runner(tmp_path, profile, iter(()))
    assert resumed.machine.counts() == {"A": 1}


def test_a_silence_whose_reopen_fails_is_one_incident_in_the_journal(tmp_path, profile, seats):
    """Issue 22: node 4 silent for 6 s. The runner gives the source up; the reopen's SDO read of
    node 4 fails too (the same silence, seen by the open). One incident in the journal, the
    events and on the capture screen; the old runner made the failed open a second one."""
    samples = list(visits(seats["A"][:3]))
    silent = EncoderTimeoutError("no answer to SYNC 224 from joint 4 (node 4)", joint=4, node=4)
    sdo = EncoderTimeoutError(
        "joint 4 (node 4) did not answer the SDO read of 0x6001 within 0.5 s", joint=4, node=4
    )

    def opener(n):
        if n in (2, 3, 4):
            raise sdo

    script = [*samples[:40], silent, *samples[40:]]
    runner, shown, opens = make_runner(
        tmp_path, profile, script, opener=opener, reopen_after_s=0.0
    )
    result = runner.run()
    assert result.complete and len(opens) == 5
    saved = read_journal(tmp_path / "session.json")
    assert saved.fault_counts == {"silent": 1}, saved.faults
    (incident,) = {f.incident: f for f in saved.faults}.values()
    assert incident.end_s is not None  # ended by the reopened source's first sample
    assert runner.machine.faults == 1
    faults = [e.message for e in events_of(shown) if e.kind is EventKind.FAULT]
    assert faults == [f"fault: {silent}"]


def test_time_the_runner_itself_is_busy_is_not_the_encoders_silence(tmp_path, profile, seats):
    """A first kernel compiled, or a forecast on a slow host, can hold the runner for longer
    than ``give_up_s``: the encoders answered every read, so the run goes on (it gave up)."""
    busy = [1]

    def slow_guide(machine, events):
        if busy:
            busy.pop()
            time.sleep(0.6)
        return []

    samples = list(visits(seats["A"][:3]))
    runner, _, _ = make_runner(tmp_path, profile, samples, guide=slow_guide, give_up_s=0.5)
    assert runner.run().complete and not busy
