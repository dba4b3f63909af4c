"""Speed of the cylindrical-pair estimator: microseconds per sample, batch and streaming.

Run: `.venv/bin/python benchmarks/pair.py`. One implementation (``pair/stream.py``): the batch
runs the per-sample code over the log, ``update`` checks one sample and runs it. Floors measured
in the same run: one numpy pass over the same readings (a copy plus a (N, 6) @ (6, 6) product)
and a bare Python call that converts a reading to six floats.
"""

from __future__ import annotations

import numpy as np
from _timing import best_of

from forceobs.demos.pair_evaluation import state_grid
from forceobs.sensors.pair.estimator import PairEstimator
from forceobs.sensors.pair.model import PairGeometry, ft_reading, sensor_rotation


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
    m = 500
    call = best_of(lambda: [[float(x) for x in w[k].tolist()] for k in range(m)], repeat=3) / m
    print(f"{n} samples; batch floor {floor * 1e6:.3f} us/sample; "
          f"per-sample call floor {call * 1e6:.2f} us")
    for env in ("static", "dynamic"):
        est = PairEstimator(environment=env)
        batch = best_of(lambda est=est: est.estimate(w)) / n
        level = best_of(lambda est=est: est.estimate(w, sensor_rotation=rot)) / n
        stream = best_of(lambda est=est: [est.update(w[k], sensor_rotation=rot[k])
                                          for k in range(m)], repeat=3) / m
        print(f"{env:8s} batch {batch * 1e6:6.2f} us/sample ({batch / floor:4.0f} x floor), "
              f"with leveling {level * 1e6:6.2f} us ({level / call:4.1f} x the call floor); "
              f"stream with leveling {stream * 1e6:6.1f} us/update "
              f"({stream / call:4.1f} x the call floor)")


if __name__ == "__main__":
    main()
