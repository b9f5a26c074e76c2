"""Shared fixtures: the default profile and small simulated captures with known truth."""

from __future__ import annotations

from pathlib import Path

import pytest

from armcal.calib.profile import ArmProfile, load_profile
from armcal.sim_fixtures.arm import NO_NOISE, SimulatedCapture, simulate_capture


@pytest.fixture(scope="session")
def profile() -> ArmProfile:
    return load_profile()


@pytest.fixture(scope="session")
def clean_capture(profile) -> SimulatedCapture:
    """Noise-free poses in two seats, 40 each."""
    return simulate_capture(profile, seats=["A", "B"], n_per_seat=40, seed=11, noise=NO_NOISE)


@pytest.fixture(scope="session")
def noisy_capture(profile) -> SimulatedCapture:
    """One seat, 100 poses, default encoder and seating noise."""
    return simulate_capture(profile, seats=["A"], n_per_seat=100, seed=5)


@pytest.fixture(autouse=True)
def records_db(tmp_path_factory, monkeypatch) -> Path:
    """Every test records calibrations in a database of its own, never the user's."""
    path = tmp_path_factory.mktemp("records") / "records.sqlite"
    monkeypatch.setenv("ARMCAL_DB", str(path))
    return path
