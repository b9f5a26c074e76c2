"""Identification against simulated arms whose true parameters are known."""

import json

import numpy as np
import pytest

from armcal.base.errors import ConfigError, IdentificationError
from armcal.calib.identify import IdentifySettings, identify, split_holdout
from armcal.calib.objective import objective
from armcal.calib.parameters import NAMES
from armcal.calib.paramfile import read_parameter_file
from armcal.calib.posefile import read_poses, write_poses
from armcal.calib.residuals import LengthReference
from armcal.calib.swarm import SwarmSettings
from armcal.cli import main
from armcal.sim_fixtures.arm import simulate_capture

# the report (plots, PDF) is not this file's subject: conftest.light_report
pytestmark = pytest.mark.usefixtures("light_report")

BAR = (LengthReference("A", "B", 300.0),)


@pytest.fixture(scope="module")
def one_seat(profile):
    return simulate_capture(profile, seats=["A"], n_per_seat=100, seed=21)


@pytest.fixture(scope="module")
def bar_capture(profile):
    return simulate_capture(
        profile, seats=["A", "B"], n_per_seat=80, seed=22, lengths_mm={("A", "B"): 300.0}
    )


def ratio_to_floor(profile, sim, x):
    """F of x over F of the truth on a fresh capture of the same arm: 1 is the noise floor."""
    fresh = simulate_capture(
        profile, seats=list(sim.seat_points_mm), n_per_seat=300, seed=99, truth=sim.truth
    )
    return objective(x, fresh.data)[0] / objective(sim.truth, fresh.data)[0]


def test_split_is_stratified_and_repeatable(bar_capture):
    train, hold = split_holdout(bar_capture.data, 0.25, seed=3)
    assert len(hold) == 40 and len(np.intersect1d(train, hold)) == 0
    assert np.sum(bar_capture.data.seats[hold] == "A") == 20
    assert np.array_equal(hold, split_holdout(bar_capture.data, 0.25, seed=3)[1])


def test_lm_reaches_the_noise_floor_on_held_out_poses(profile, one_seat):
    settings = IdentifySettings(algorithm="lm")
    result = identify(one_seat.data, profile, settings=settings)
    assert ratio_to_floor(profile, one_seat, result.parameters) < 1.08
    assert result.before["holdout"].objective_mm > 100 * result.after["holdout"].objective_mm


def test_one_seat_holds_what_it_cannot_see(profile, one_seat):
    result = identify(one_seat.data, profile, settings=IdentifySettings(algorithm="lm"))
    held = set(result.held)
    assert {"a0", "d1", "alpha0", "theta0_1"} <= held  # rigid motion of the base
    assert len({"d6", "lz"} & held) == 1  # only d6 + lz is seen
    assert len({"d2", "d3", "d4"} & held) == 2  # only d2 + d3 + d4 is seen
    assert "theta0_6" in held  # the probe lies (nearly) on the joint 6 axis
    assert result.scale_held_by == "a2" and "a2" in held  # no length reference
    for name in result.held:
        assert result.parameters[NAMES.index(name)] == profile.nominal[NAMES.index(name)]
    assert any("scale is held by fixing a2" in note for note in result.notes)


def test_identified_parameters_approach_the_truth(profile, bar_capture):
    result = identify(
        bar_capture.data, profile, lengths=BAR, settings=IdentifySettings(algorithm="lm")
    )
    assert result.scale_held_by is None and "a2" not in result.held
    truth, x = bar_capture.truth, result.parameters
    # well-seen parameters land within a few standard deviations of the truth
    for name in ("a3", "alpha1", "alpha2", "theta0_2", "theta0_3", "lx", "ly"):
        i = NAMES.index(name)
        assert abs(x[i] - truth[i]) < 5 * result.precision.std[name] + 1e-4, name
    assert abs(result.after["train"].length_errors_mm["A-B"]) < 0.002


def test_bar_makes_the_scale_identifiable(profile, bar_capture):
    """Without a bar the fitted lengths are scaled with a2; with one, a2 itself comes out."""
    with_bar = identify(
        bar_capture.data, profile, lengths=BAR, settings=IdentifySettings(algorithm="lm")
    )
    i = NAMES.index("a2")
    assert abs(with_bar.parameters[i] - bar_capture.truth[i]) < 0.05
    assert with_bar.precision.std["a2"] < 0.05


def test_mcso_lm_is_repeatable_and_reaches_the_floor(profile, one_seat):
    settings = IdentifySettings(seed=4, swarm=SwarmSettings(iterations=600))
    a = identify(one_seat.data, profile, settings=settings)
    b = identify(one_seat.data, profile, settings=settings)
    assert np.array_equal(a.parameters, b.parameters)
    assert len(a.history) == 601 and np.all(np.diff(a.history) <= 0)
    assert ratio_to_floor(profile, one_seat, a.parameters) < 1.08


def test_mcso_alone_improves_on_nominal(profile, one_seat):
    settings = IdentifySettings(algorithm="mcso", swarm=SwarmSettings(iterations=800))
    result = identify(one_seat.data, profile, settings=settings)
    assert result.after["holdout"].objective_mm < result.before["holdout"].objective_mm / 3


def test_progress_and_cancel(profile, one_seat):
    import threading

    cancel = threading.Event()
    seen = []

    def progress(stage, iteration, best):
        seen.append((stage, iteration))
        if iteration == 50:
            cancel.set()

    settings = IdentifySettings(algorithm="mcso", swarm=SwarmSettings(iterations=5000))
    result = identify(one_seat.data, profile, settings=settings, progress=progress, cancel=cancel)
    assert len(result.history) < 100
    assert list(dict.fromkeys(stage for stage, _ in seen)) == [
        "identifiability",
        "mcso",
        "validation",
    ]
    seen.clear()
    identify(one_seat.data, profile, settings=IdentifySettings(algorithm="lm"), progress=progress)
    assert [stage for stage, _ in seen] == [
        "identifiability",
        "least squares",
        "validation",
        "refit",
    ]


def test_too_few_poses_is_refused_with_what_to_collect(profile):
    sim = simulate_capture(profile, seats=["A"], n_per_seat=12, seed=1)
    with pytest.raises(IdentificationError, match=r"too few poses in seat A.*capture more"):
        identify(sim.data, profile, settings=IdentifySettings(algorithm="lm"))


def test_poses_that_barely_move_are_refused(profile, one_seat):
    still = one_seat.data.subset(np.zeros(40, dtype=int))  # the same pose forty times
    with pytest.raises(IdentificationError, match="too alike"):
        identify(still, profile, settings=IdentifySettings(algorithm="lm"))


def test_length_naming_an_absent_seat_is_refused(profile, one_seat):
    with pytest.raises(ConfigError, match="names seat 'B', which is not in the data"):
        identify(one_seat.data, profile, lengths=BAR)


def test_unknown_algorithm_is_refused():
    with pytest.raises(ConfigError, match=r"unknown algorithm .gradient.*mcso\+lm"):
        IdentifySettings(algorithm="gradient")


# --- the solve command ------------------------------------------------------------------------


# 160 poses in two seats predict a worst point and length of about 32 and 41 um as 95 % upper
# bounds (issue 26), which fail the 25 um defaults. These tests are about what solve writes and
# prints, not its verdict: they allow 60 um.
LOOSE = ["--tol-point-mm", "0.06", "--tol-length-mm", "0.06"]


@pytest.fixture(scope="module")
def bar_poses(tmp_path_factory, bar_capture):
    path = tmp_path_factory.mktemp("solve") / "poses.csv"
    write_poses(path, bar_capture.data)
    return path


def test_solve_writes_the_parameter_file_and_json(tmp_path, bar_poses, capsys, bar_capture):
    out = tmp_path / "params.toml"
    code = main(
        [
            "solve",
            str(bar_poses),
            "--algo",
            "lm",
            "--length",
            "A-B=300.000",
            "--out",
            str(out),
            "--json",
            *LOOSE,
        ]
    )
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    assert set(report["parameters"]) == {"a_mm", "alpha_deg", "d_mm", "theta0_deg", "probe_mm"}
    f = report["objective_mm"]
    assert f["after_holdout"] < f["before_holdout"] / 100 and f["after_train"] < 0.03
    assert f["written_all"] < f["before_all"] / 100
    assert "a0" in report["held_fixed"] and report["time_s"] > 0
    written = read_parameter_file(out)
    assert written.identification["algorithm"] == "lm"
    assert written.identification["pose_count"] == 160
    assert written.identification["objective_after_mm"] == pytest.approx(f["written_all"])
    assert written.identification["data_sha256"] == read_poses(bar_poses).digest()
    assert np.allclose(written.parameters[6:12], report["parameters"]["alpha_deg"])


def test_solve_prints_a_readable_summary(bar_poses, capsys):
    assert main(["solve", str(bar_poses), "--algo", "lm", "--length", "A-B=300", *LOOSE]) == 0
    out = capsys.readouterr().out
    assert "holdout (training fit): F" in out and "all (written): F" in out
    assert "held at nominal: a0" in out and "length A-B" in out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--algo", "magic"], "invalid choice: 'magic'"),
        (["--length", "A-Q=300"], "names seat 'Q', which is not in the data"),
        (["--length", "A-B=-3"], "must be finite and above 0 mm"),
    ],
)
def test_solve_refuses_bad_input_and_writes_nothing(tmp_path, bar_poses, capsys, args, message):
    out = tmp_path / "params.toml"
    try:
        code = main(["solve", str(bar_poses), "--out", str(out), *args])
    except SystemExit as exit_:  # argparse refuses before armcal runs
        code = exit_.code
    assert code != 0
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_solve_refuses_a_profile_whose_nominal_is_outside_its_bounds(tmp_path, bar_poses, capsys):
    from importlib import resources

    text = (resources.files("armcal.calib.profiles") / "table1.toml").read_text()
    bad = tmp_path / "arm.toml"
    bad.write_text(text.replace("probe_mm = [0.0, 0.0, 47.0]", "probe_mm = [0.0, 0.0, 70.0]", 1))
    out = tmp_path / "params.toml"
    assert main(["solve", str(bar_poses), "--profile", str(bad), "--out", str(out)]) == 2
    assert "nominal lies outside its own bounds for lz" in capsys.readouterr().err
    assert not out.exists()


def test_a_fit_no_better_than_nominal_on_held_out_poses_is_refused(profile):
    """An arm that is exactly nominal: fitting only chases the noise, and the held-out poses
    show it; armcal says so instead of writing a worse file."""
    sim = simulate_capture(profile, seats=["A"], n_per_seat=60, seed=8, truth=profile.nominal)
    with pytest.raises(IdentificationError, match="worse than nominal on held-out poses"):
        identify(sim.data, profile, settings=IdentifySettings(algorithm="lm"))


def test_two_small_seats_are_refused_with_what_to_collect(profile):
    sim = simulate_capture(profile, seats=["A", "B"], n_per_seat=16, seed=2)
    with pytest.raises(IdentificationError, match="too few poses: 24 for training, at least 27"):
        identify(sim.data, profile, settings=IdentifySettings(algorithm="lm"))
