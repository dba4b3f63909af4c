"""Speed of the cylindrical-pair estimator: microseconds per sample, batch and streaming.

Run: `.venv/bin/python benchmarks/pair.py`. The floor is one numpy pass over the same readings
(a copy plus a (N, 6) @ (6, 6) product), measured on the same run.
"""

from __future__ import annotations

import numpy as np
from _timing import best_of

from forceobs.observers.pair.estimator import PairEstimator
from forceobs.observers.pair.evaluation import state_grid
from forceobs.observers.pair.model import PairGeometry, ft_reading, sensor_rotation


def main() -> None:
    geo = PairGeometry()
    grid = state_grid(geo)
    reps = 40
    w = np.repeat(ft_reading(geo, grid["f_a"], grid["f_b"], grid["d_a"], grid["d_b"],
                             theta=grid["theta"]), reps, axis=0)
    rot = np.repeat(sensor_rotation(grid["theta"]), reps, axis=0)
    n = len(w)
    X = np.eye(6)
    floor = best_of(lambda: (w.copy() @ X).sum()) / n
    print(f"{n} samples; floor {floor * 1e6:.3f} us/sample")
    for env in ("static", "dynamic"):
        est = PairEstimator(environment=env)
        batch = best_of(lambda est=est: est.estimate(w)) / n
        level = best_of(lambda est=est: est.estimate(w, sensor_rotation=rot)) / n
        m = 500
        stream = best_of(lambda est=est, m=m: [est.update(w[k]) for k in range(m)],
                         repeat=3) / m
        print(f"{env:8s} batch {batch * 1e6:8.2f} us/sample ({batch / floor:6.0f} x floor), "
              f"with leveling {level * 1e6:8.2f} us ({level / floor:6.0f} x), "
              f"stream {stream * 1e6:8.1f} us/sample ({stream / floor:8.0f} x)")


if __name__ == "__main__":
    main()
