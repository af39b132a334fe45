"""Inverse dynamics: animuscle's batched Newton-Euler against a Python loop over Pinocchio's rnea.

    python benchmarks/bench_inverse_dynamics.py [--frames 10000] [--repeat 5] [--seed 0]

Both compute the generalised forces tau (n, 9) of the sagittal 7-segment model (Winter's
proportions, 70 kg, 1.75 m; the demo subject of :mod:`animuscle.demo`) for the same random
states. The script checks that they agree to 1e-9 of the torque scale, prints the best of
``--repeat`` runs of each and their ratio, and exits with status 1 if they disagree.
Pinocchio's Python API has no batched rnea, so its peer is one call per frame; its C++
loop is not timed here.
"""

from __future__ import annotations

import argparse
import platform
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import pinocchio as pin  # noqa: E402
from _pinocchio_model import pinocchio_model  # noqa: E402
from _timing import best_time  # noqa: E402

import animuscle  # noqa: E402
from animuscle.demo import demo_model  # noqa: E402
from animuscle.skeleton import inverse_dynamics  # noqa: E402

TOLERANCE = 1e-9  # relative to the largest |tau|


def random_states(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Walking-like q, q̇, q̈ (n, 9): pelvis over a 5 m walkway, joint angles in their
    ranges, velocities of a few rad/s, accelerations of tens of rad/s²."""
    rng = np.random.default_rng(seed)
    q = np.column_stack([
        rng.uniform(0.0, 5.0, n), rng.uniform(0.85, 0.95, n), rng.normal(-0.07, 0.05, n),
        *[c for _ in range(2) for c in (rng.uniform(-0.35, 0.6, n), rng.uniform(0.0, 1.1, n),
                                        rng.uniform(-0.45, 0.4, n))]])
    qd = rng.normal(0.0, 3.0, (n, 9))
    qd[:, 0] += 1.3
    qdd = rng.normal(0.0, 30.0, (n, 9))
    return q, qd, qdd


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=10_000)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    model = demo_model(70.0, 1.75)
    pm, _ = pinocchio_model(model)
    data = pm.createData()
    q, qd, qdd = random_states(args.frames, args.seed)
    rows = [(q[k], qd[k], qdd[k]) for k in range(args.frames)]  # contiguous rows, made once

    def pinocchio_loop():
        return np.array([pin.rnea(pm, data, a, b, c) for a, b, c in rows])

    inverse_dynamics(model, q[:10], qd[:10], qdd[:10])  # warm up
    t_ours, tau = best_time(lambda: inverse_dynamics(model, q, qd, qdd), args.repeat)
    t_pin, expected = best_time(pinocchio_loop, max(1, min(args.repeat, 3)))

    scale = max(1.0, float(np.abs(expected).max()))
    error = float(np.abs(tau - expected).max())
    ok = error <= TOLERANCE * scale
    n = args.frames
    print(f"inverse dynamics, sagittal 7-segment model, {n} frames "
          f"(animuscle {animuscle.__version__}, pinocchio {pin.__version__}, numpy {np.__version__}, "
          f"Python {platform.python_version()})")
    print(f"  animuscle inverse_dynamics, batched : {1e3 * t_ours:9.2f} ms  ({1e6 * t_ours / n:7.3f} µs/frame)"
          f"  best of {args.repeat}")
    print(f"  pinocchio rnea, Python loop         : {1e3 * t_pin:9.2f} ms  ({1e6 * t_pin / n:7.3f} µs/frame)"
          f"  best of {max(1, min(args.repeat, 3))}")
    ratio = t_pin / t_ours
    verdict = f"animuscle {ratio:.2f}x faster" if ratio >= 1 else f"animuscle {1 / ratio:.2f}x slower"
    print(f"  ratio pinocchio / animuscle time    : {ratio:9.2f}    ({verdict})")
    print("  pinocchio batched in C++            :  not available from Python (skipped)")
    print(f"  max |tau - tau_pinocchio|           : {error:.3e} (torque scale {scale:.3e}; "
          f"tolerance {TOLERANCE:g} relative) -> {'agree' if ok else 'DISAGREE'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
