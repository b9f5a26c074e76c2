"""How long the whole test suite takes: ``scripts/test`` in a fresh clone, as a newcomer meets it.

Clones this checkout's HEAD into a temporary folder (so the compile caches are as cold as a
fresh clone has them: no ``__pycache__``, numba cache or ``.mypy_cache``), runs ``scripts/setup``
there (not timed), then times ``scripts/test --durations=20`` and prints each stage's wall time
(ruff, the host tests, mypy and the vcan tests beside them, the whole), the CPU time of everything
it ran, and the 20 slowest host tests. The budget is 300 s on this 2-core machine, idle.

    .venv/bin/python bench/suite.py [--here] [--keep] [pytest args for the host tests]

``--here`` times this checkout instead (its caches warm); ``--keep`` leaves the clone.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BUDGET_S = 300.0


def run_suite(checkout: Path, pytest_args: list[str]) -> tuple[int, str, float, float]:
    """``scripts/test --durations=20`` in ``checkout``: exit status, output, wall and CPU s."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(
        ["scripts/test", "--durations=20", *pytest_args],
        cwd=checkout,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return done.returncode, done.stdout, wall, cpu


def clone(into: Path) -> Path:
    """A fresh clone of this checkout's HEAD, set up by its own ``scripts/setup``."""
    checkout = into / "armcal"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(checkout)], check=True)
    head = subprocess.run(
        ["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.strip()
    subprocess.run(["git", "checkout", "-q", head], cwd=checkout, check=True)
    print(f"fresh clone of {head[:10]} in {checkout}; scripts/setup (not timed) ...", flush=True)
    setup = subprocess.run(["scripts/setup"], cwd=checkout, capture_output=True, text=True)
    if setup.returncode != 0:
        sys.exit(f"scripts/setup failed in the clone:\n{(setup.stdout + setup.stderr)[-3000:]}")
    return checkout


def slowest(output: str) -> list[str]:
    """The lines of pytest's ``slowest 20 durations`` section."""
    lines = output.splitlines()
    start = next((i for i, line in enumerate(lines) if "slowest 20 durations" in line), None)
    if start is None:
        return []
    found = [line for line in lines[start + 1 :] if re.match(r"^\d+\.\d+s ", line)]
    return found[:20]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--here", action="store_true", help="time this checkout, not a clone")
    parser.add_argument("--keep", action="store_true", help="leave the fresh clone")
    args, pytest_args = parser.parse_known_args()
    top = Path(tempfile.mkdtemp(prefix="armcal-suite-"))
    try:
        checkout = ROOT if args.here else clone(top)
        load = os.getloadavg()[0]
        status, output, wall, cpu = run_suite(checkout, pytest_args)
    finally:
        if not args.keep:
            shutil.rmtree(top, ignore_errors=True)
    print(output[-6000:] if status else "\n".join(output.splitlines()[-3:]))
    print(f"\nscripts/test: exit {status}, load average {load:.1f} at the start")
    for name, seconds in re.findall(r"^stage (\S+): ([\d.]+) s$", output, re.M):
        print(f"  {name:<11} {float(seconds):7.1f} s")
    print(f"  {'wall':<11} {wall:7.1f} s (budget {BUDGET_S:.0f} s)")
    print(f"  {'cpu':<11} {cpu:7.1f} s (every process it ran)")
    print("the 20 slowest host tests:")
    for line in slowest(output):
        print(f"  {line}")
    sys.exit(status)


if __name__ == "__main__":
    main()
