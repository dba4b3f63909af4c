"""`forceobs localize` takes the model's uncertainty bands from the command line, as `forceobs
detect` does: the flag then says what the declared error allows (tests/test_contact_localize.py
shows on the same push that the default bands do move its estimate by more than 1 cm)."""

from __future__ import annotations

import json

import numpy as np

from forceobs.cli import main
from forceobs.sim.pushes import Push, push_truth, simulate_pushes

PUSH = Push("link5", [0.0379, 0.0028, 0.174], [-36.3, 2.88, 3.74], start=0.1, duration=0.45,
            rise=0.05)
Q0 = np.array([0.2307, -0.7691, 1.4573, 0.4698, 0.6908, -0.613, -0.5085])
MOTION = {"amplitude": np.array([0.2, 0.23, 0.17, 0.15, 0.15, 0.12, 0.23]),
          "frequency": np.array([0.51, 0.48, 0.46, 0.37, 0.54, 0.39, 0.4]),
          "phase": np.array([5.89, 1.07, 2.33, 2.66, 5.58, 2.51, 3.15])}


def test_declared_bands_reach_the_flag(ulna7, tmp_path, capsys):
    log = simulate_pushes(ulna7, [PUSH], q0=Q0, duration=0.65, noise="encoder", seed=1012,
                          **MOTION)
    path = tmp_path / "push.npz"
    log.save(path)
    truth = push_truth(ulna7, log)
    hold = (log.t > 0.2) & (log.t < 0.5)
    # K = 200 (the localizer's own default; the command's is the observer's, 1000)
    base = ["localize", str(path), "--robot", "ulna7", "--detection", "constant",
            "--threshold", "1.0", "--seed", "1", "--gain", "200"]
    flags = {}
    for key, bands in (("plant", ["--coulomb", "0", "--viscous", "0", "--mass", "0",
                                  "--rotor", "0"]), ("default", [])):
        out = tmp_path / f"{key}.npz"
        assert main([*base, *bands, "--out", str(out)]) == 0
        with np.load(out) as z:
            err = np.linalg.norm(z["point_world"][hold] - truth.point[hold, 0], axis=1)
            flags[key] = float(z["ambiguous"][hold].mean())
            settings = json.loads(str(z["settings"]))
        assert np.median(err) < 0.005                 # the estimate is right either way
        assert settings["links"]
    assert flags == {"plant": 0.0, "default": 1.0}
    # a band that is no band: exit 2, named, nothing written
    bad = tmp_path / "bad.npz"
    assert main([*base, "--coulomb", "-5", "--out", str(bad)]) == 2
    assert "--coulomb" in capsys.readouterr().err
    assert not bad.exists()
