"""The one reopening reader: its answer timeout counts from the first open, not from its
creation (a runner compiles its kernels in between, seconds on a cold cache)."""

from __future__ import annotations

import itertools
import time

import pytest
from capture_helpers import ScriptedSource, sample

from armcal.acquisition.reader import ReopeningReader
from armcal.base.errors import NoAnswerError
from armcal.drivers.errors import EncoderTimeoutError

ANGLES = (10.0, 20.0, 30.0, 40.0, 50.0, 60.0)


def test_the_answer_timeout_counts_from_the_first_open_not_the_readers_creation():
    reader = ReopeningReader(
        lambda: ScriptedSource(iter([sample(1.0, ANGLES)])).open(), answer_timeout_s=0.2
    )
    time.sleep(0.3)  # longer than the answer timeout, before anything is opened
    with reader:
        reading = reader.read()
    assert reading.sample is not None and reading.faults == ()
    assert reader.answered


def test_encoders_silent_from_the_first_open_never_answered_naming_the_last_error():
    silent = EncoderTimeoutError("joint 2 (node 2) did not answer", joint=2, node=2)
    reader = ReopeningReader(
        lambda: ScriptedSource(itertools.repeat(silent)).open(),
        answer_timeout_s=0.05,
        read_timeout_s=0.01,
    )
    with reader, pytest.raises(NoAnswerError, match=r"within 0.05 s of opening: joint 2"):
        while True:
            reading = reader.read()
            assert reading.sample is None
            assert reading.fault_counts == {"silent": 1}  # one incident however many reads
