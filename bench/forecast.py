"""The guided capture's forecast: how long one update takes, and what it costs the readers.

1. Timing: one forecast (live least-squares fit, predicted accuracy, the per-seat and per-joint
   what-ifs) of the README's 4-seat, 2-bar simulated data at 50, 100 and 200 poses, in this
   process (``forecast_poses``, the thread-based guide's cost) and through the worker process
   (``ProcessForecast``: the same plus pickling both ways); median and longest of ``--repeat``.
2. ``--tui``: the README's guided main job (4 seats, 2 bars, ``--target-um``) in the TUI,
   headless (Textual's ``run_test``), with ``--busy-cores`` cores kept busy; prints the poses, the
   fault incidents by kind (from the journal: SYNCs missed by a starved reader show as
   ``host-timing`` or ``silent``), whether the target was reached and the forecast times.

    .venv/bin/python bench/forecast.py [--repeat 5] [--tui] [--busy-cores 1]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from encoders import busy_cores  # the one busy-loop helper of the benchmarks

from armcal import api
from armcal.acquisition.guidance import ProcessForecast, forecast_poses
from armcal.base.blas import limit_blas_threads
from armcal.calib.posedata import PoseData
from armcal.sim_fixtures.arm import simulate_capture

SEATS = ["A", "B", "C", "D"]
LENGTHS = {("A", "B"): 300.0, ("C", "B"): 300.0}
BARS = tuple(api.LengthReference(a, b, mm) for (a, b), mm in LENGTHS.items())


def timing(repeat: int) -> list[dict]:
    profile = api.load_profile()
    sim = simulate_capture(profile, seats=SEATS, n_per_seat=50, seed=0, lengths_mm=LENGTHS)
    rows = []
    worker = ProcessForecast(profile, BARS)
    try:
        for poses in (50, 100, 200):
            per_seat = poses // len(SEATS)
            keep = [i for s in SEATS for i in (sim.data.seats == s).nonzero()[0][:per_seat]]
            data = PoseData(sim.data.readings_deg[keep], sim.data.seats[keep])
            worker(data)  # the worker process's first call imports and compiles
            row: dict = {"poses": poses}
            for name, run in (
                ("in_process", lambda d=data: forecast_poses(profile, BARS, d)),
                ("worker_process", lambda d=data: worker(d)),
            ):
                times = []
                for _ in range(repeat):
                    start = time.perf_counter()
                    run()
                    times.append(1000.0 * (time.perf_counter() - start))
                row[name] = {"median_ms": statistics.median(times), "max_ms": max(times)}
            rows.append(row)
            print(
                f"{poses:4d} poses: in this process median {row['in_process']['median_ms']:.0f} ms "
                f"(longest {row['in_process']['max_ms']:.0f}); through the worker process "
                f"median {row['worker_process']['median_ms']:.0f} ms "
                f"(longest {row['worker_process']['max_ms']:.0f})"
            )
    finally:
        worker.close()
    return rows


async def guided_tui_run(folder: Path) -> dict:
    from armcal.tui.app import ArmcalApp
    from armcal.tui.session import Session

    profile = api.load_profile()
    capture = api.capture_settings(SEATS, 20, target_um=api.DEFAULT_TARGET_UM, simulated=True)
    journal = folder / "params.journal.json"
    start_s = time.monotonic()
    with api.simulated_source(profile, capture, lengths_mm=LENGTHS, move_s=0.15, hold_s=0.3) as src:
        session = Session(
            source=src,
            profile=profile,
            display_params=profile.nominal,
            capture=capture,
            journal_path=journal,
            lengths=BARS,
            identify=api.IdentifySettings(),
            out_path=folder / "params.toml",
            target_um=api.DEFAULT_TARGET_UM,
        )
        app = ArmcalApp(session)
        async with app.run_test(size=(80, 24)) as pilot:
            await pilot.press("c")
            while not app.screen.query("Banner") or "REACHED" not in str(
                app.screen.query_one("Banner").action
            ):
                await pilot.pause(0.5)
                if time.monotonic() - start_s > 900:
                    break
            await pilot.press("l")  # the capture stops and saves its journal
            await pilot.pause(1.0)
    doc = json.loads(journal.read_text())
    guidance = doc["runs"][-1].get("guidance", {})
    times = guidance.get("update_ms", [])
    return {
        "wall_s": round(time.monotonic() - start_s, 1),
        "poses": len(doc["poses"]),
        "fault_incidents": doc["fault_counts"],
        "faults": sum(doc["fault_counts"].values()),
        "reached": guidance.get("reached"),
        "forecast_median_ms": statistics.median(times) if times else None,
        "forecast_max_ms": max(times) if times else None,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--tui", action="store_true", help="also the guided TUI run under load")
    parser.add_argument("--busy-cores", type=int, default=1)
    args = parser.parse_args()
    results: dict = {"cpus": os.cpu_count(), "timing": timing(args.repeat)}
    if args.tui:
        with busy_cores(args.busy_cores), tempfile.TemporaryDirectory() as folder:
            load = os.getloadavg()[0]
            run = asyncio.run(guided_tui_run(Path(folder)))
        run |= {"busy_cores": args.busy_cores, "load_before": round(load, 2)}
        results["tui"] = run
        print(
            f"guided TUI run, {args.busy_cores} cores kept busy (load {load:.1f} on "
            f"{os.cpu_count()} CPUs): {run['poses']} poses in {run['wall_s']} s, target reached "
            f"{run['reached']}, {run['faults']} faults {run['fault_incidents'] or ''}; forecast "
            f"median {run['forecast_median_ms']} ms, longest {run['forecast_max_ms']} ms"
        )
    out = Path(__file__).parent / "results" / "forecast.json"
    out.write_text(json.dumps(results, indent=2) + "\n")
    print(f"saved {out}")


if __name__ == "__main__":
    limit_blas_threads()
    main()
