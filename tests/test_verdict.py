"""One verdict: held-out deviations and the predicted worst point and length errors against the
tolerances, the same in the summary, --json, the result event, the report and the record."""

from __future__ import annotations

import json
from types import SimpleNamespace

import pytest

from armcal import api
from armcal.base import exit_status
from armcal.calib.posefile import write_poses
from armcal.cli import main
from armcal.records import Records
from armcal.sim_fixtures.arm import simulate_capture

# the report (plots, PDF) is not this file's subject: conftest.light_report
pytestmark = pytest.mark.usefixtures("light_report")


@pytest.fixture(scope="module")
def bar_poses(tmp_path_factory):
    """Two seats a 300 mm bar apart, 40 poses each."""
    profile = api.load_profile()
    sim = simulate_capture(
        profile, seats=["A", "B"], n_per_seat=40, seed=3, lengths_mm={("A", "B"): 300.0}
    )
    path = tmp_path_factory.mktemp("verdict") / "poses.csv"
    write_poses(path, sim.data)
    return path


def solve(poses, *options):
    return main(["solve", str(poses), "--algo", "lm", "--length", "A-B=300", *options])


def test_solve_fails_tight_tolerances_and_passes_loose_ones(bar_poses, capsys):
    assert solve(bar_poses, "--json", "--tol-point-mm", "0.0001") == exit_status.CALIBRATION_FAILED
    tight = json.loads(capsys.readouterr().out)
    assert tight["passed"] is False and tight["tol_point_mm"] == 0.0001
    assert "predicted_worst_point_um" in tight["failed"]
    assert tight["figures_um"]["predicted_worst_point_um"] == pytest.approx(
        tight["accuracy"]["worst_point_um"]
    )
    assert solve(bar_poses, "--json", "--tol-point-mm", "1", "--tol-length-mm", "1") == 0
    loose = json.loads(capsys.readouterr().out)
    assert loose["passed"] is True and loose["failed"] == [] and loose["tol_length_mm"] == 1.0
    assert set(loose["figures_um"]) == {
        "largest_deviation_um",
        "predicted_worst_point_um",
        "predicted_worst_length_um",
    }


def test_a_failing_calibration_says_fail_and_why_everywhere(
    tmp_path, bar_poses, capsys, records_db
):
    out = tmp_path / "params.toml"
    code = solve(bar_poses, "--out", str(out), "--tol-point-mm", "1", "--tol-length-mm", "0.0001")
    assert code == exit_status.CALIBRATION_FAILED
    printed = capsys.readouterr().out
    line = next(t for t in printed.splitlines() if t.startswith("FAIL - "))
    assert line.startswith("FAIL - predicted worst length (95 % bound) ") and line.endswith(
        " > 0.1 um"
    )
    assert f"{out} is written but failed its tolerances: do not load it" in printed
    assert out.exists()  # written, and said to be failed: docs/acquisition.md
    report = json.loads((tmp_path / "params.report" / "report.json").read_text())
    assert report["header"]["verdict"].startswith(line + "; calibrated: F ")
    with Records(records_db) as records:
        (record,) = records.list()
    assert record.verdict == report["header"]["verdict"]
    assert record.figures["passed"] is False and record.figures["tol_length_mm"] == 0.0001


def test_the_result_event_carries_the_verdict(tmp_path, bar_poses):
    seen = []
    profile = api.load_profile()
    bar = (api.LengthReference("A", "B", 300.0),)
    done = api.solve(
        bar_poses,
        profile,
        lengths=bar,
        settings=api.IdentifySettings(algorithm="lm"),
        outputs=api.check_outputs(api.Outputs(tmp_path / "p.toml", record=False)),
        tolerances=api.Tolerances(0.5, 0.5),
        job=api.JobContext(api.Emitter(seen.append, "test")),
    )
    (result,) = [e for e in seen if e["event"] == "result"]
    assert result["passed"] is True and done.verdict.passed
    assert result["figures_um"] == done.verdict.to_dict()["figures_um"]
    assert (result["tol_point_mm"], result["tol_length_mm"]) == (0.5, 0.5)


@pytest.mark.parametrize("tol_mm, word", [(0.05, "PASS"), (0.011, "FAIL")])
def test_the_largest_held_out_deviation_of_the_worst_seat_is_judged(tol_mm, word):
    seats = [SimpleNamespace(spat_max_mm=0.004), SimpleNamespace(spat_max_mm=0.012)]
    train = SimpleNamespace(seats=[SimpleNamespace(spat_max_mm=0.1)])
    accuracy = SimpleNamespace(worst_point_um=3.0, worst_length_um=None, coverage=0.95)
    holdout = SimpleNamespace(seats=seats)
    result = SimpleNamespace(
        after={"train": train, "holdout": holdout}, validation=holdout, accuracy=accuracy
    )
    judged = api.judge(result, api.Tolerances(tol_mm, 1.0))
    assert judged.word == word
    assert judged.figures[0].value_um == pytest.approx(12.0)
    assert len(judged.figures) == 2  # no bar: no length figure
    if word == "FAIL":
        assert judged.line() == "FAIL - held-out largest deviation 12.0 > 11 um"
