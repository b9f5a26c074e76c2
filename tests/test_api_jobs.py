"""The API's jobs stop cleanly: a refused plan captures nothing, Ctrl-C and a cancel keep the
journal and identify nothing, the identification's stages are named once."""

from __future__ import annotations

import threading

import pytest
from capture_helpers import ScriptedSource, seats_fixture, visits  # noqa: F401 - fixture

from armcal import api
from armcal.acquisition.journal import read_journal
from armcal.base.errors import ConfigError
from armcal.sim_fixtures.arm import simulate_capture


def scripted(script, opened: list) -> api.Source:
    samples = iter(script)

    def opener():
        opened.append(1)
        return ScriptedSource(samples).open()

    return api.Source("scripted", {}, "scripted", opener=opener)


def test_a_plan_the_identification_refuses_captures_nothing(tmp_path, profile):
    opened: list = []
    capture = api.capture_settings(("A",), 3, simulated=True)
    with pytest.raises(ConfigError, match="--seats/--poses-per-seat/--holdout"):
        api.calibrate(
            scripted([], opened),
            profile,
            capture,
            api.check_outputs(api.Outputs(tmp_path / "p.toml")),
        )
    assert opened == [] and list(tmp_path.iterdir()) == []


def test_ctrl_c_saves_the_journal_and_identifies_nothing(tmp_path, profile, seats):
    samples = list(visits(seats["A"][:5]))
    events: list = []
    capture = api.capture_settings(("A",), 40, simulated=True, hold_s=0.2)
    source = scripted([*samples[:110], KeyboardInterrupt()], [])
    with pytest.raises(KeyboardInterrupt):
        api.calibrate(
            source,
            profile,
            capture,
            api.check_outputs(api.Outputs(tmp_path / "p.toml")),
            settings=api.IdentifySettings(algorithm="lm", holdout_fraction=0.0),
            job=api.JobContext(api.Emitter(events.append, "test")),
        )
    assert len(read_journal(tmp_path / "p.journal.json").poses) == 2
    assert not (tmp_path / "p.toml").exists()
    kinds = [e["event"] for e in events]
    assert "acquisition_end" in kinds and "identify" not in kinds


def test_a_cancel_ends_the_capture_with_cancelled_and_the_journal_kept(tmp_path, profile, seats):
    cancel = threading.Event()
    samples = list(visits(seats["A"][:5]))

    def stop_after_two(snapshot, events):
        if sum(snapshot.counts.values()) >= 2:
            cancel.set()

    capture = api.capture_settings(("A",), 40, simulated=True, hold_s=0.2)
    with pytest.raises(api.Cancelled, match="keeps its poses; nothing identified"):
        api.calibrate(
            scripted(samples, []),
            profile,
            capture,
            api.check_outputs(api.Outputs(tmp_path / "p.toml")),
            job=api.JobContext(cancel=cancel, listeners=(stop_after_two,)),
        )
    assert len(read_journal(tmp_path / "p.journal.json").poses) == 2
    assert not (tmp_path / "p.toml").exists()


def test_identify_names_its_stages_and_a_cancel_leaves_no_result(profile):
    data = simulate_capture(profile, seats=["A", "B"], n_per_seat=20, seed=4).data
    settings = api.IdentifySettings(algorithm="lm")
    seen: list = []
    followed = api.JobContext(stages=lambda s, i, f: seen.append(s))
    api.identify(data, profile, settings=settings, job=followed)
    assert tuple(dict.fromkeys(seen)) == api.stages(settings)
    assert [s.label("mcso+lm") for s in api.stages(api.IdentifySettings())] == [
        "identifiability",
        "swarm (mcso)",
        "least squares",
        "validation",
        "refit on all poses",
    ]
    cancel = threading.Event()
    cancel.set()
    with pytest.raises(api.Cancelled):
        api.identify(data, profile, settings=settings, job=api.JobContext(cancel=cancel))
