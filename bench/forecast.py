"""The guided capture's forecast: how long one update takes, and what it costs the readers.

1. Timing: the forecast (live least-squares fit, predicted accuracy, the per-seat and per-joint
   what-ifs) of the README's 4-seat, 2-bar simulated data following the capture pose by pose
   (the seats in turn), the last ``--repeat`` updates up to 60, 100 and 200 poses: cold
   (``forecast_poses``, a fresh fit each update, the cost before the warm start), warm
   (``LiveForecast``) and warm through the worker process (``ProcessForecast``: pickling both
   ways); median and longest.
2. ``--tui``: the README's guided main job (4 seats, 2 bars, ``--target-um``) in the TUI,
   headless (Textual's ``run_test``, 80x24; the simulated device in its child process as with
   ``armcal tui --simulate``), with ``--busy-cores`` cores kept busy; prints the poses, the fault
   incidents by kind (from the journal: SYNCs missed by a starved reader show as ``host-timing``,
   ``silent`` or ``late``), those that began while a forecast ran (the journal's
   ``update_spans_s``: attributed to forecasting), whether the target was reached and the
   forecast times.

    .venv/bin/python bench/forecast.py [--repeat 5] [--tui] [--busy-cores 1]
"""

from __future__ import annotations

import argparse
import asyncio
import functools
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from encoders import busy_cores  # the one busy-loop helper of the benchmarks
from timing import times_ms  # the benchmarks' one timing loop

from armcal import api
from armcal.acquisition.guidance import ProcessForecast
from armcal.base.blas import limit_blas_threads
from armcal.calib.forecast import LiveForecast, forecast_poses
from armcal.calib.posedata import PoseData
from armcal.sim_fixtures.arm import simulate_capture

SEATS = ["A", "B", "C", "D"]
LENGTHS = {("A", "B"): 300.0, ("C", "B"): 300.0}
BARS = tuple(api.LengthReference(a, b, mm) for (a, b), mm in LENGTHS.items())


def timing(repeat: int) -> list[dict]:
    """At each size, ``repeat`` updates following the capture pose by pose (the last at that
    size): cold (a fresh forecast each update, as before the warm start), warm in this process
    (:class:`LiveForecast`), and warm through the worker process (pickling both ways)."""
    profile = api.load_profile()
    sim = simulate_capture(profile, seats=SEATS, n_per_seat=50, seed=0, lengths_mm=LENGTHS)
    rows = []
    worker = ProcessForecast(profile, BARS)
    try:
        # the seats in turn, so that every prefix has poses enough in each seat to fit
        keep = np.stack([(sim.data.seats == s).nonzero()[0] for s in SEATS], axis=1).ravel()
        for poses in (60, 100, 200):
            steps = [
                PoseData(sim.data.readings_deg[keep[:n]], sim.data.seats[keep[:n]])
                for n in range(poses - repeat, poses + 1)
            ]
            live = LiveForecast(profile, BARS)
            live(steps[0])  # the warm start's cold first call
            worker(steps[0])  # the same in the worker (its first call also imports, compiles)
            row: dict = {"poses": poses}
            row["cold"] = times_ms(functools.partial(forecast_poses, profile, BARS), steps[1:])
            row["warm"] = times_ms(live, steps[1:])
            row["warm_worker_process"] = times_ms(worker, steps[1:])
            rows.append(row)
            cold, warm, far = row["cold"], row["warm"], row["warm_worker_process"]
            print(
                f"{poses:4d} poses, median (longest) of {repeat} updates, wall [CPU]: cold "
                f"{cold['median_ms']:.0f} ms ({cold['max_ms']:.0f}) [{cold['cpu_median_ms']:.0f}]"
                f", warm {warm['median_ms']:.0f} ms ({warm['max_ms']:.0f}) "
                f"[{warm['cpu_median_ms']:.0f}], warm through the worker process "
                f"{far['median_ms']:.0f} ms ({far['max_ms']:.0f})"
            )
    finally:
        worker.close()
    return rows


#: Fault kinds a SYNC window the reader or the simulated nodes missed shows as.
MISSED_SYNC = {"host-timing", "silent", "late"}
#: A fault this close to a forecast (s) is laid against it.
MARGIN_S = 0.05


def _during(t_s: float, spans: list[list[float]]) -> bool:
    """``t_s`` fell while a forecast ran (within ``MARGIN_S``)."""
    return any(a - MARGIN_S <= t_s <= b + MARGIN_S for a, b in spans)


async def guided_tui_run(folder: Path) -> dict:
    from armcal.tui.app import ArmcalApp
    from armcal.tui.session import Session

    profile = api.load_profile()
    capture = api.capture_settings(SEATS, 20, target_um=api.DEFAULT_TARGET_UM, simulated=True)
    journal = folder / "params.journal.json"
    start_s = time.monotonic()
    operator = api.SimulatorSettings(
        lengths_mm=tuple((a, b, mm) for (a, b), mm in LENGTHS.items()), move_s=0.15, hold_s=0.3
    )
    with api.simulated_source(profile, capture, operator) as src:
        session = Session(
            source=src,
            profile=profile,
            display_params=profile.nominal,
            capture=capture,
            plan=api.plan_session(journal, capture, profile),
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
    spans = guidance.get("update_spans_s", [])
    missed = [f for f in doc["faults"] if f["kind"] in MISSED_SYNC]
    during = [f for f in doc["faults"] if _during(f["start_s"], spans)]
    return {
        "wall_s": round(time.monotonic() - start_s, 1),
        "poses": len(doc["poses"]),
        "fault_incidents": doc["fault_counts"],
        "faults": sum(doc["fault_counts"].values()),
        "missed_sync_incidents": len(missed),
        "faults_during_a_forecast": len(during),
        "missed_sync_during_a_forecast": sum(f["kind"] in MISSED_SYNC for f in during),
        "forecasts": len(spans),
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
            f"{run['reached']}, {run['faults']} faults {run['fault_incidents'] or ''} "
            f"({run['missed_sync_incidents']} of missed SYNCs); during one of the "
            f"{run['forecasts']} forecasts: {run['faults_during_a_forecast']} faults, "
            f"{run['missed_sync_during_a_forecast']} of missed SYNCs; forecast median "
            f"{run['forecast_median_ms']} ms, longest {run['forecast_max_ms']} ms"
        )
    out = Path(__file__).parent / "results" / "forecast.json"
    out.write_text(json.dumps(results, indent=2) + "\n")
    print(f"saved {out}")


if __name__ == "__main__":
    limit_blas_threads()
    main()
