"""``armcal export``: a journal's poses as a pose file that ``armcal solve`` identifies to the
calibration's record: the same ``data_sha256`` and the same parameters."""

from __future__ import annotations

import json

import numpy as np
import pytest
from tui_helpers import captured_journal

from armcal import api
from armcal.acquisition.journal import read_journal
from armcal.calib.identify import IdentifySettings
from armcal.calib.paramfile import read_parameter_file
from armcal.cli import main

# the report (plots, PDF) is not this file's subject: conftest.light_report
pytestmark = pytest.mark.usefixtures("light_report")


def test_solve_on_the_export_reports_the_records_data_hash_and_parameters(
    tmp_path, profile, capsys
):
    journal_path = tmp_path / "session.json"
    captured_journal(journal_path, profile, 30, seats=("A", "B"))
    data = read_journal(journal_path).pose_data()
    result = api.identify(data, profile, settings=IdentifySettings(algorithm="lm"))
    judged = api.CalibrationResult.judged(result, api.Tolerances.of(profile))
    api.finish(judged, data, profile, api.check_outputs(api.Outputs(tmp_path / "params.toml")))
    (record,) = api.history()
    poses = tmp_path / "poses.csv"
    assert main(["export", str(journal_path), "--out", str(poses)]) == 0
    assert (
        f"wrote 60 poses to {poses} (data_sha256 {record.data_sha256})" in capsys.readouterr().out
    )
    out = tmp_path / "again.toml"
    # 60 poses without a bar predict a worst point of about 42 um as a 95 % upper bound (issue
    # 26), over the 25 um default; this test is about the hash and parameters: allow 60 um.
    loose = ["--tol-point-mm", "0.06", "--tol-length-mm", "0.06"]
    assert main(["solve", str(poses), "--algo", "lm", "--out", str(out), "--json", *loose]) == 0
    solved = json.loads(capsys.readouterr().out)
    assert solved["data_sha256"] == record.data_sha256
    np.testing.assert_allclose(read_parameter_file(out).parameters, record.parameters, atol=1e-9)


def test_export_of_a_missing_journal_is_refused(tmp_path, capsys):
    assert main(["export", str(tmp_path / "none.json"), "--out", str(tmp_path / "p.csv")]) == 2
    assert "none.json" in capsys.readouterr().err
    assert not (tmp_path / "p.csv").exists()
