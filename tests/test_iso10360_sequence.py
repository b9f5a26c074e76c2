"""The guided ISO 10360-12 sequence: the probe capture machine, the simulated arm probing its
artefacts, the figures of true, identified-like and wrong parameters, the report and the command."""

import json
import re
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from test_events import documented

from armcal.acquisition.probing import (
    Counts,
    ProbeCapture,
    ProbeSettings,
    hemisphere_directions,
    reverification_plan,
)
from armcal.api import reverification as rv
from armcal.api.context import JobContext
from armcal.base.errors import Cancelled
from armcal.calib import iso10360 as iso
from armcal.calib.parameters import NAMES
from armcal.calib.profile import load_profile
from armcal.cli import main
from armcal.drivers.base import EncoderStatus, FaultEvent, Sample
from armcal.events import Emitter
from armcal.sim_fixtures.arm import true_parameters

ROOT = Path(__file__).resolve().parents[1]
MPE = {"p_size": 10.0, "p_form": 10.0, "l_dia": 20.0, "e_uni": 25.0}
SMALL = Counts(
    sphere_points=10,
    sphere_positions=2,
    articulation_points=5,
    articulations=3,
    length_placements=3,
    length_repetitions=2,
)


def sample(t, angles, events=()):
    return Sample(t, np.asarray(angles, float), (0,) * 6, (EncoderStatus.OK,) * 6, events=events)


def test_probe_capture_takes_one_still_point_per_prompt_after_a_move():
    plan = reverification_plan(
        Counts(
            sphere_points=5,
            sphere_positions=1,
            articulations=2,
            length_placements=1,
            length_repetitions=1,
        )
    )
    machine = ProbeCapture(plan, ProbeSettings(hold_s=0.25))
    here, there = np.zeros(6), np.full(6, 5.0)
    taken = [machine.feed(sample(i * 0.01, here)) for i in range(100)]
    assert not any(taken)  # still from the start: the arm has not moved to the point
    moved = [machine.feed(sample(1.0 + i * 0.01, here + i)) for i in range(5)]
    still = [machine.feed(sample(1.1 + i * 0.01, there)) for i in range(100)]
    assert not any(moved)
    points = [p for p in still if p is not None]
    assert len(points) == 1  # held on: still one point, the next needs a move
    assert points[0].readings_deg == pytest.approx(there)
    assert points[0].prompt is plan[0] and machine.prompt is plan[1]
    fault = FaultEvent(2.5, "silent", "joint 3 silent", joint=3)
    machine.feed(sample(2.2, here))
    got = [
        machine.feed(sample(2.3 + i * 0.01, there, (fault,) if i == 20 else ())) for i in range(40)
    ]
    assert not any(got)  # the fault restarted the window: 0.19 s still after it
    assert machine.feed(sample(2.3 + 0.46, there)) is not None


def test_plan_names_each_point_articulation_and_placement():
    plan = reverification_plan(Counts())
    assert len(plan) == 25 * 2 + 5 * 5 + 7 * 3 * 2
    texts = [p.text for p in plan]
    assert "sphere at position 2, point 25 of 25" in texts[49]
    assert "L_Dia articulation 2 (elbow up, wrist rolled 90 deg), point 1 of 5" in texts[55]
    assert texts[-1] == "length standard placement 7, repetition 3: seat the probe in end B"
    d = hemisphere_directions(25)
    assert np.linalg.norm(d, axis=1) == pytest.approx(1.0) and (d[:, 2] > 0.17).all()


def test_a_cancelled_reverification_probes_and_judges_nothing():
    """The job's cancel ends the probing with Cancelled: no point, no figure, no result."""
    events: list = []
    cancel = threading.Event()
    cancel.set()
    job = JobContext(Emitter(events.append, "t"), cancel=cancel)
    spec = rv.simulated_specification(MPE, counts=SMALL)
    with (
        rv.simulated_probing_source(load_profile(), seed=0) as source,
        pytest.raises(Cancelled, match="reverification cancelled: nothing judged"),
    ):
        rv.reverify(source.truth, source, spec, job=job, today="2027-07-01")
    assert not {"probed", "figure", "result"} & {e["event"] for e in events}


@pytest.fixture(scope="module")
def probed():
    """The simulated arm (seed 0) probes the small sequence once; figures of any parameters."""
    profile = load_profile()
    spec = rv.simulated_specification(MPE, counts=SMALL)
    events = []

    emitter = Emitter(events.append, "t")
    with rv.simulated_probing_source(profile, seed=0) as source:
        job = JobContext(emitter)
        done = rv.reverify(source.truth, source, spec, job=job, today="2027-07-01")
    return profile, spec, done, events


def test_true_parameters_give_every_figure_below_half_its_mpe(probed):
    _, _, done, events = probed
    assert done.passed
    for f in done.figures:
        assert abs(f.value_um) < f.mpe_um / 2, f.name
    figures = [e for e in events if e["event"] == "figure"]
    assert [e["name"] for e in figures] == ["P_Size", "P_Form", "L_Dia", "E_Uni"]
    assert sum(e["event"] == "probed" for e in events) == len(reverification_plan(SMALL))
    keys = documented()
    for event in events:
        assert set(event) <= keys[event["event"]], event
    assert [e["event"] for e in events][:3] == ["start", "warning", "warning"]
    assert [e["event"] for e in events][-5:] == ["figure"] * 4 + ["result"]


def test_nominal_and_another_arms_parameters_fail_naming_the_figures(probed):
    profile, spec, done, _ = probed
    *_, nominal = rv.figures_of(profile.nominal, done.points, spec)
    assert not any(f.passed for f in nominal)
    other = true_parameters(profile, 0).copy()
    other[NAMES.index("a2")] += 0.01  # another arm: its upper arm 10 um longer
    *_, figures = rv.figures_of(other, done.points, spec)
    failed = [f.name for f in figures if not f.passed]
    assert "P_Form" in failed and "L_Dia" in failed and "E_Uni" not in failed


def test_report_json_recomputed_by_the_separate_script(probed, tmp_path):
    done = probed[2]
    path = tmp_path / "report.json"
    path.write_text(json.dumps(done.to_dict()))
    out = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "iso10360_recompute.py"), str(path)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    assert "largest difference 0.0" in out.stdout


def test_guard_band_rule_fails_a_figure_within_mpe_but_not_mpe_minus_u(probed):
    _, spec, done, _ = probed
    value = next(f.value_um for f in done.figures if f.key == "e_uni")
    tight = dict(MPE, e_uni=abs(value) + 0.5 * spec.standard.uncertainty_um)
    for rule, passed in (("simple", True), ("guard-band", False)):
        s = rv.simulated_specification(tight, counts=SMALL, rule=rule)
        *_, figures = rv.figures_of(true_parameters(load_profile(), 0), done.points, s)
        assert next(f for f in figures if f.key == "e_uni").passed is passed


def command(tmp_path, *extra):
    truth = tmp_path / "truth.toml"
    if not truth.exists():
        assert (
            main(
                [
                    "simulate-poses",
                    "--seats",
                    "A",
                    "--poses-per-seat",
                    "3",
                    "--out",
                    str(tmp_path / "p.csv"),
                    "--truth",
                    str(truth),
                ]
            )
            == 0
        )
    mpe = [
        "--mpe-p-size-um",
        "10",
        "--mpe-p-form-um",
        "10",
        "--mpe-l-dia-um",
        "20",
        "--mpe-e-uni-um",
        "25",
    ]
    small = [
        "--sphere-points",
        "8",
        "--articulations",
        "2",
        "--length-placements",
        "2",
        "--length-repetitions",
        "1",
    ]
    return main(
        [
            "reverify",
            "--simulate",
            "--params",
            str(truth),
            *mpe,
            *small,
            "--report",
            str(tmp_path / "rv"),
            *extra,
        ]
    )


def test_command_passes_the_true_arm_and_writes_the_report(tmp_path, capsys):
    assert command(tmp_path) == 0
    out = capsys.readouterr().out
    assert "reverification PASS" in out and "EUni:Tact.AArm" in out
    report = json.loads((tmp_path / "rv" / "report.json").read_text())
    assert len(report["points"]) == 8 * 2 + 5 * 2 + 2 * 2
    assert {"readings_deg", "ball_centre_mm", "test", "group"} <= set(report["points"][0])


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--sphere-diameter-mm", "0"], "reference sphere's diameter must be a positive diameter"),
        (["--length-mm", "320"], "beyond the gross-error limit"),
        (["--sphere-points", "4"], "sphere_points must be an integer in 5..1000"),
    ],
)
def test_command_bad_input_is_named_and_writes_nothing(tmp_path, capsys, extra, message):
    assert command(tmp_path, *extra) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "rv").exists()


def test_one_sided_points_fail_the_fit_by_name():
    d = hemisphere_directions(25, low_deg=80.0)
    with pytest.raises(iso.IllConditionedSphereError, match="all on one side"):
        iso.size_and_form(14.0 * d, 25.0, 3.0)


def _poppler(tool: str) -> str:
    found = shutil.which(tool)
    if found is None:
        pytest.skip(f"no {tool} (poppler-utils, which scripts/setup installs)")
    return found


def test_certificate_shows_every_figure_against_its_mpe_on_numbered_simulated_pages(
    tmp_path, capsys
):
    assert command(tmp_path, "--operator", "J. Tech", "--mpe-e-uni-um", "0.5") == 1
    assert "reverification FAIL (E_Uni)" in capsys.readouterr().out
    folder = tmp_path / "rv"
    page = (folder / "report.html").read_text()
    for designation in iso.DESIGNATIONS.values():
        assert designation in page
    assert "0.5 \u00b5m" in page and "FAIL" in page and "simulated bar B-300" in page
    pages = int(
        re.search(
            r"^Pages:\s+(\d+)",
            subprocess.run(
                [_poppler("pdfinfo"), str(folder / "report.pdf")], capture_output=True, text=True
            ).stdout,
            re.M,
        ).group(1)
    )
    for n in range(1, pages + 1):
        text = subprocess.run(
            [_poppler("pdftotext"), "-f", str(n), "-l", str(n), str(folder / "report.pdf"), "-"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        assert f"page {n} of {pages}" in text and "SIMULATED" in text
        if n == 1:
            assert "EUni:Tact.AArm" in text and "J. Tech" in text


def test_the_profiles_specification_section_sets_mpes_and_is_checked(tmp_path, capsys):
    truth = tmp_path / "truth.toml"
    assert main(["simulate-poses", "--seats", "A", "--poses-per-seat", "3",
                 "--out", str(tmp_path / "p.csv"), "--truth", str(truth)]) == 0  # fmt: skip
    small = ["--sphere-points", "8", "--articulations", "2", "--length-placements", "2",
             "--length-repetitions", "1", "--no-record", "--json"]  # fmt: skip
    capsys.readouterr()
    assert main(["reverify", "--simulate", "--params", str(truth), *small]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [f["mpe_um"] for f in out["figures"]] == [10.0, 10.0, 20.0, 25.0]  # table1.toml's
    builtin = (ROOT / "calib" / "profiles" / "table1.toml").read_text()
    bad = tmp_path / "arm.toml"
    bad.write_text(builtin.replace("mpe_l_dia_um = 20.0", "mpe_l_dai_um = 20.0"))
    argv = ["reverify", "--simulate", "--params", str(truth), "--profile", str(bad), *small]
    assert main(argv) == 2
    assert "[specification] mpe_l_dai_um: not a setting" in capsys.readouterr().err


def test_a_real_arm_needs_its_encoders_and_its_artefacts_certificates(tmp_path, capsys):
    truth = tmp_path / "truth.toml"
    assert main(["simulate-poses", "--seats", "A", "--poses-per-seat", "3",
                 "--out", str(tmp_path / "p.csv"), "--truth", str(truth)]) == 0  # fmt: skip
    capsys.readouterr()
    assert main(["reverify", "--params", str(truth)]) == 2
    assert "give the encoders (--config FILE or --transport ...)" in capsys.readouterr().err
    assert main(["reverify", "--params", str(truth), "--transport", "can"]) == 2
    err = capsys.readouterr().err
    assert "needs --sphere-diameter-mm, --sphere-u-um, --probe-diameter-mm, --length-mm" in err


def test_the_length_placements_lie_in_the_volume_the_prediction_covers():
    from armcal.calib.volumetric import workspace_poses
    from armcal.sim_fixtures.probing import LENGTH_PLACEMENTS_MM, length_ends_mm

    points = workspace_poses(load_profile()).points_mm
    reach = np.hypot(points[:, 0], points[:, 1])
    for placement in LENGTH_PLACEMENTS_MM:
        for end in length_ends_mm(placement):
            assert reach.min() <= np.hypot(end[0], end[1]) <= reach.max(), placement
            assert points[:, 2].min() <= end[2] <= points[:, 2].max(), placement
