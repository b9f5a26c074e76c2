"""The live view's encoder loop on a scripted source: faults delivered, a stuck source reopened."""

from __future__ import annotations

import threading

from capture_helpers import sample
from test_acquisition_runner import ScriptedSource

from armcal.drivers.errors import BusError, DriverInitError, EncoderTimeoutError
from armcal.tui.session import read_live


def test_faults_are_delivered_counted_and_a_stuck_source_reopened():
    stuck = BusError("receive thread stopped")
    stuck.permanent = True  # retrying will not clear it: reopen at once
    after = BusError("error frame")  # on the reopened source: a new incident
    script = iter([sample(1.0, [1.0] * 6), stuck, after, sample(2.0, [2.0] * 6)])
    opens, shown, stop = [], [], threading.Event()

    def opener():
        opens.append(1)
        if len(opens) == 1:
            raise DriverInitError("port busy")
        return ScriptedSource(script).open()

    def deliver(reading):
        shown.append(reading)
        if len(shown) == 5:
            stop.set()

    read_live(opener, deliver, stop, read_timeout_s=0, reopen_interval_s=0, refresh_s=0)
    assert len(opens) == 3  # failed, opened, reopened after the stuck fault
    failed_open, first, *faults, last = shown
    assert failed_open.fault.message == "port busy" and failed_open.sample is None
    assert first.sample.timestamp_s == 1.0 and first.fault is None
    assert [f.fault.kind for f in faults] == ["bus", "bus"] and faults[0].fault.permanent
    assert last.sample.timestamp_s == 2.0
    assert last.fault_counts == {"open": 1, "bus": 2}  # incidents, kept across reopens


def test_a_silence_that_outlasts_a_reopen_is_one_incident():
    """The reader gives the silent source up and opens a new one; the encoder is still silent
    there: one incident (its number kept), counted once, ended by the new source's sample."""
    silent = EncoderTimeoutError("joint 4 (node 4) did not answer", joint=4, node=4)
    scripts = iter([[sample(1.0, [1.0] * 6), silent], [silent], [sample(2.0, [2.0] * 6)]])
    shown, stop = [], threading.Event()

    def deliver(reading):
        shown.append(reading)
        if reading.sample is not None and reading.sample.timestamp_s == 2.0:
            stop.set()

    def opener():
        return ScriptedSource(iter(next(scripts))).open()

    read_live(opener, deliver, stop, read_timeout_s=0, reopen_after_s=0, refresh_s=0)
    faults = [r.fault for r in shown if r.fault is not None]
    assert len(faults) == 2 and len({f.incident for f in faults}) == 1
    (ended,) = shown[-1].sample.events
    assert ended.incident == faults[0].incident and ended.end_s is not None
    assert shown[-1].fault_counts == {"silent": 1}
