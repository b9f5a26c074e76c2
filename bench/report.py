"""How long the report takes: building report.json, drawing the PNGs, writing the folder.

For a simulated two-seat capture with a bar (the main job's shape) at several pose counts,
identified by least squares, prints the time of each part, best of ``--repeat`` runs (wall, and
this process's CPU time in brackets: what an idle machine would take), and the files' sizes.
The imports are timed once, separately; "fresh process" is the whole folder written by a new
process (imports, first figure and first PDF included), as each ``armcal solve`` pays it.

    .venv/bin/python bench/report.py [--poses 40,100,1000] [--repeat 3]

``--poses`` counts poses per seat: 100 is the 200-pose calibration of the budget (2 s).
"""

from __future__ import annotations

import argparse
import pickle
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from armcal.base.blas import limit_blas_threads
from armcal.calib.identify import IdentifySettings, identify
from armcal.calib.profile import load_profile
from armcal.calib.residuals import LengthReference
from armcal.sim_fixtures.arm import simulate_capture


def best_of(repeat: int, fn, *args) -> tuple[str, object]:
    """The shortest of ``repeat`` timed calls of ``fn(*args)`` as ``wall s (cpu)``, and its
    value."""
    times, value = [], None
    for _ in range(repeat):
        start, cpu = time.perf_counter(), time.process_time()
        value = fn(*args)
        times.append((time.perf_counter() - start, time.process_time() - cpu))
    wall, cpu = min(times)
    return f"{wall:5.2f} s ({cpu:4.2f})", value


def fresh_process(doc: dict) -> str:
    """The whole folder written by a new process from ``doc``: ``wall s (cpu)``."""
    with tempfile.TemporaryDirectory() as folder:
        saved = Path(folder) / "doc.pickle"
        saved.write_bytes(pickle.dumps(doc))
        done = subprocess.run(
            [sys.executable, __file__, "--fresh", str(saved)],
            capture_output=True,
            text=True,
            check=True,
        )
    return done.stdout.strip()


def write_fresh(saved: str) -> None:
    """In a new process: import the report modules, write the report of a pickled document."""
    start, cpu = time.perf_counter(), time.process_time()
    from armcal.report import writer

    doc = pickle.loads(Path(saved).read_bytes())
    with tempfile.TemporaryDirectory() as folder:
        writer.write_report(folder, doc)
    print(f"{time.perf_counter() - start:5.2f} s ({time.process_time() - cpu:4.2f})")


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
        t_all, written = best_of(repeat, writer.write_report, Path(folder) / "r", doc)
        assert isinstance(written, list)
        size = sum(p.stat().st_size for p in written)
    assert isinstance(doc, dict)
    fresh = fresh_process(doc)
    return f"{2 * n:6d} {t_doc:>17} {t_plots:>15} {t_all:>15} {fresh:>15} {size / 1e3:6.0f} kB"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", default="40,100,1000", help="poses per seat, comma separated")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--fresh", help=argparse.SUPPRESS)  # the child of fresh_process
    args = parser.parse_args()
    if args.fresh:
        write_fresh(args.fresh)
        return
    start = time.perf_counter()
    import weasyprint  # noqa: F401 - imported by the first report.pdf

    import armcal.report.writer  # noqa: F401 - timed: matplotlib and the report modules

    print(f"import matplotlib, WeasyPrint, the report: {time.perf_counter() - start:.2f} s")
    print(
        f"{'poses':>6} {'report.json dict':>17} {'plots':>15} {'whole folder':>15} "
        f"{'fresh process':>15} {'size':>9}"
    )
    for n in (int(v) for v in args.poses.split(",")):
        print(measure(n, args.repeat))


if __name__ == "__main__":
    limit_blas_threads()
    main()
