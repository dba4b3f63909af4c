"""Fast paths of the observer: chunked `observe` files, closed-form eigenvalues, bounded LSQ."""

from __future__ import annotations

import numpy as np
import pytest

import forceobs
from forceobs.cli import main
from forceobs.friction.models import _bounded_lsq
from forceobs.observers import estimate_wrench, momentum_residual


@pytest.fixture(scope="module")
def jittered_log(ulna7, tmp_path_factory):
    """A jittered 0.7-3 ms clock, moving arm, torque = gravity + a push on joint 2."""
    rng = np.random.default_rng(7)
    t = np.concatenate([[0.0], np.cumsum(1e-3 * rng.uniform(0.7, 3.0, 999))])
    q = ulna7.neutral() + 0.4 * np.sin(2 * np.pi * 0.7 * t[:, None] + np.arange(ulna7.nq))
    v = np.gradient(q, t, axis=0)
    tau = ulna7.dynamics.gravity_batch(q)
    tau[:, 1] += 3.0 * (t > 0.5)
    log = forceobs.JointLog(t, q, v, tau)
    path = tmp_path_factory.mktemp("chunked") / "run.npz"
    log.save(path)
    return log, path


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
def test_chunked_output_equals_the_in_memory_estimate(ulna7, jittered_log, tmp_path,
                                                      monkeypatch, suffix):
    log, path = jittered_log
    monkeypatch.setattr("forceobs.observers.momentum.CHUNK", 123)      # 9 chunks, odd seams
    out = tmp_path / f"est{suffix}"
    assert main(["observe", str(path), "--robot", "ulna7", "--gain", "200",
                 "--out", str(out)]) == 0
    r = momentum_residual(ulna7, log, gain=200.0)
    f = estimate_wrench(ulna7, log.q, r, ulna7.tool_frame)
    if suffix == ".npz":
        with np.load(out, allow_pickle=False) as z:
            got = {k: z[k] for k in z.files}
        assert got["t"].tolist() == log.t.tolist()
        res, force, cond = got["residual"], got["force"], got["condition"]
    else:
        data = np.loadtxt(out, delimiter=",", skiprows=2)
        assert data.shape == (len(log), 1 + ulna7.nv + 3 + 1)
        res, force, cond = data[:, 1:8], data[:, 8:11], data[:, 11]
    assert np.array_equal(res, r)          # chunk seams change nothing, %.17g round-trips
    assert np.array_equal(force, f.values) and np.array_equal(cond, f.condition)
    assert sorted(p.name for p in tmp_path.iterdir()) == [out.name]   # no scratch files left


def test_a_failing_chunk_leaves_no_file(ulna7, jittered_log, tmp_path, monkeypatch):
    log, path = jittered_log
    monkeypatch.setattr("forceobs.observers.momentum.CHUNK", 200)
    from forceobs.observers import wrench

    calls = []
    real = wrench.WrenchEstimator.solve

    def failing(self, J, R):
        calls.append(1)
        if len(calls) == 3:
            raise forceobs.ForceobsError("simulated failure in chunk 3")
        return real(self, J, R)

    monkeypatch.setattr(wrench.WrenchEstimator, "solve", failing)
    out = tmp_path / "est.npz"
    assert main(["observe", str(path), "--robot", "ulna7", "--out", str(out)]) == 2
    assert list(tmp_path.iterdir()) == []


def test_bounded_least_squares_by_hand():
    """min |A x - y| with x0, x1 >= 0: a fit whose free optimum has a negative slope."""
    v = np.linspace(-1.0, 1.0, 201)
    v = v[v != 0]
    A = np.column_stack([np.sign(v), v, np.ones_like(v)])
    free = _bounded_lsq(A, 2.0 * np.sign(v) + 0.5 * v + 0.1, 2)
    assert np.allclose(free, [2.0, 0.5, 0.1], atol=1e-12)
    # y = 2 sign(v) - v: the viscous bound is active; by hand (sign(v), v correlated on the
    # grid) the best Fc with Fv = 0 is mean(|y|) = 2 - mean(|v|), F0 = 0
    x = _bounded_lsq(A, 2.0 * np.sign(v) - v, 2)
    assert x[1] == 0.0
    assert np.isclose(x[0], 2.0 - np.abs(v).mean(), atol=1e-12) and abs(x[2]) < 1e-12


def test_closed_form_eigenvalues_against_known_spectra(rng):
    """R diag(l) R^T with chosen l (well and ill conditioned, repeated, zero) gives back l."""
    from forceobs.observers.wrench import symmetric_eigenvalues

    spectra = np.array([[1.0, 2.0, 3.0], [1e-9, 1.0, 5.0], [2.0, 2.0, 2.0], [0.0, 0.0, 4.0],
                        [0.0, 0.0, 0.0], [0.3, 7.0, 7.0], [1e-3, 1e-3, 10.0]])
    lam = np.repeat(spectra, 40, axis=0) * rng.uniform(0.1, 10.0, (len(spectra) * 40, 1))
    Rq, _ = np.linalg.qr(rng.normal(size=(len(lam), 3, 3)))
    G = Rq @ (lam[:, :, None] * np.swapaxes(Rq, 1, 2))
    ev = symmetric_eigenvalues(G)
    assert np.abs(ev - lam).max(axis=1).max() <= 1e-12 * lam.max()
    # the smallest eigenvalue (the condition number) to relative precision where it is > 0
    pos = lam[:, 0] > 0
    assert np.abs(ev[pos, 0] / lam[pos, 0] - 1).max() < 1e-6


def test_a_non_finite_chunk_writes_nothing(ulna7, jittered_log, tmp_path, monkeypatch, capsys):
    """NaN in the third chunk's estimate: exit 2 naming its first row and time, no file."""
    log, path = jittered_log
    monkeypatch.setattr("forceobs.observers.momentum.CHUNK", 200)
    from forceobs.observers import wrench

    real = wrench.WrenchEstimator.solve
    calls = []

    def nan_in_chunk_3(self, J, R):
        calls.append(1)
        w, c = real(self, J, R)
        if len(calls) == 3:
            w[17] = np.nan
        return w, c

    monkeypatch.setattr(wrench.WrenchEstimator, "solve", nan_in_chunk_3)
    out = tmp_path / "est.csv"
    assert main(["observe", str(path), "--robot", "ulna7", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    row = 2 * 199 + 1 + 17            # chunks of 200 samples share one sample at each seam
    assert "not finite" in err and f"row {row + 1} " in err
    assert f"t = {log.t[row]:.6g} s" in err
    assert list(tmp_path.iterdir()) == []
