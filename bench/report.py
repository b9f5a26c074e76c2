"""How long the report takes: building report.json, drawing the PNGs, writing the folder.

For a simulated two-seat capture with a bar (the main job's shape) at several pose counts,
identified by least squares, prints the time of each part, best of ``--repeat`` runs, and the
files' sizes. matplotlib's import is timed once, separately (the first report of a process
pays it).

    .venv/bin/python bench/report.py [--poses 40,200,1000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from armcal.base.blas import limit_blas_threads
from armcal.calib.identify import IdentifySettings, identify
from armcal.calib.profile import load_profile
from armcal.calib.residuals import LengthReference
from armcal.sim_fixtures.arm import simulate_capture


def best_of(repeat: int, fn, *args) -> tuple[float, object]:
    """The shortest of ``repeat`` timed calls of ``fn(*args)``, and its value."""
    times, value = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        value = fn(*args)
        times.append(time.perf_counter() - start)
    return min(times), value


def measure(n: int, repeat: int) -> str:
    """One row: ``n`` poses per seat in two seats with a bar."""
    from armcal.report import plots, writer
    from armcal.report.content import Header, calibration_report

    profile = load_profile()
    bar = (LengthReference("A", "B", 300.0),)
    sim = simulate_capture(
        profile, seats=["A", "B"], n_per_seat=n, seed=1, lengths_mm={("A", "B"): 300.0}
    )
    result = identify(sim.data, profile, lengths=bar, settings=IdentifySettings("lm"))
    header = Header(profile.name, profile.source)
    t_doc, doc = best_of(repeat, calibration_report, result, sim.data, profile, header)
    t_plots, _ = best_of(repeat, plots.draw_all, doc)
    with tempfile.TemporaryDirectory() as folder:
        t_all, written = best_of(repeat, writer.write_report, folder, doc)
        size = sum(Path(p).stat().st_size for p in written)  # type: ignore[attr-defined]
    return f"{2 * n:6d} {t_doc:14.3f} s {t_plots:6.2f} s {t_all:10.2f} s {size / 1e3:6.0f} kB"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", default="40,200,1000", help="poses per seat, comma separated")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    start = time.perf_counter()
    import armcal.report.writer  # noqa: F401 - timed: matplotlib and the report modules

    print(f"import matplotlib and the report modules: {time.perf_counter() - start:.2f} s")
    print(f"{'poses':>6} {'report.json dict':>16} {'plots':>8} {'whole folder':>12} {'size':>8}")
    for n in (int(v) for v in args.poses.split(",")):
        print(measure(n, args.repeat))


if __name__ == "__main__":
    limit_blas_threads()
    main()
