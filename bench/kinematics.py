"""Speed of the batched kinematics and objective: P = 100 parameter sets by N = 100 poses.

Prints pose evaluations per second (P x N tips per call) for the numba kernel and, for scale, a
plain numpy version that reuses the sensor angles' cos/sin; and F evaluations per second.
Single-threaded (numba's njit runs on one core). Target: 50 million pose evaluations per second.

    .venv/bin/python bench/kinematics.py [--seconds 2]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from timing import rate  # the benchmarks' one timing loop

from armcal.base.blas import limit_blas_threads
from armcal.calib.kinematics import PoseSet, tip_points
from armcal.calib.objective import objective
from armcal.calib.profile import load_profile
from armcal.sim_fixtures.arm import simulate_capture


def numpy_tips(params: np.ndarray, pose_set: PoseSet) -> np.ndarray:
    """The same chain in plain numpy, vectorised over (P, N), sensor cos/sin reused."""
    p = params.shape[0]
    n = len(pose_set)
    x = np.broadcast_to(params[:, 24, None], (p, n)).copy()
    y = np.broadcast_to(params[:, 25, None], (p, n)).copy()
    z = np.broadcast_to(params[:, 26, None], (p, n)).copy()
    for j in range(5, -1, -1):
        ca, sa = (
            np.cos(np.deg2rad(params[:, 6 + j, None])),
            np.sin(np.deg2rad(params[:, 6 + j, None])),
        )
        c0, s0 = (
            np.cos(np.deg2rad(params[:, 18 + j, None])),
            np.sin(np.deg2rad(params[:, 18 + j, None])),
        )
        c = c0 * pose_set.cos[j] - s0 * pose_set.sin[j]
        s = s0 * pose_set.cos[j] + c0 * pose_set.sin[j]
        z = z + params[:, 12 + j, None]
        qx = c * x - s * y + params[:, j, None]
        qy = s * x + c * y
        x, y, z = qx, ca * qy - sa * z, sa * qy + ca * z
    return np.stack([x, y, z], axis=2)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=2.0, help="time per measurement")
    args = parser.parse_args()
    profile = load_profile()
    sim = simulate_capture(profile, seats=["A"], n_per_seat=100, seed=1)
    rng = np.random.default_rng(0)
    swarm = profile.nominal + rng.uniform(-1, 1, (100, 27)) * profile.half_width
    poses = sim.data.pose_set
    assert np.abs(numpy_tips(swarm, poses) - tip_points(swarm, poses)).max() < 1e-9
    per_call = swarm.shape[0] * len(poses)
    figures = {
        "P": swarm.shape[0],
        "N": len(poses),
        "numba_tip_pose_evals_per_s": rate(lambda: tip_points(swarm, poses), args.seconds)
        * per_call,
        "numpy_tip_pose_evals_per_s": rate(lambda: numpy_tips(swarm, poses), args.seconds)
        * per_call,
    }
    f_calls = rate(lambda: objective(swarm, sim.data), args.seconds)
    figures["objective_calls_per_s"] = f_calls
    figures["objective_F_evals_per_s"] = f_calls * swarm.shape[0]
    figures["objective_pose_evals_per_s"] = f_calls * per_call
    print(f"batch P = {figures['P']} parameter sets x N = {figures['N']} poses, one core")
    print(f"  tips, numba kernel   : {figures['numba_tip_pose_evals_per_s'] / 1e6:8.1f} M poses/s")
    print(f"  tips, plain numpy    : {figures['numpy_tip_pose_evals_per_s'] / 1e6:8.1f} M poses/s")
    print(
        f"  objective F (fused)  : {figures['objective_F_evals_per_s'] / 1e3:8.1f} k F/s "
        f"({figures['objective_pose_evals_per_s'] / 1e6:.1f} M poses/s, "
        f"{1e3 / f_calls:.3f} ms per swarm call)"
    )
    out = Path(__file__).parent / "results" / "kinematics.json"
    out.write_text(json.dumps(figures, indent=2) + "\n")
    print(f"saved {out}")


if __name__ == "__main__":
    limit_blas_threads()
    main()
