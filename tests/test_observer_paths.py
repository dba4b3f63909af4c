"""Fast paths of the observer: chunked `observe` files, closed-form eigenvalues, bounded LSQ."""

from __future__ import annotations

import numpy as np
import pytest
import reference_observer as reference

import forceobs
from forceobs.cli import main
from forceobs.friction.models import bounded_lstsq
from forceobs.observers import estimate_residual, estimate_wrench
from forceobs.observers.momentum import MomentumTerms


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
    # the truth: the observer written out sample by sample (tests/reference_observer.py), with
    # ulna7's friction preset, no chunks
    fr = ulna7.friction
    ref = reference.residual(ulna7.model, log.t, log.q, log.v, log.tau, 200.0,
                             None if fr is None else fr.torque(log.v))
    # and the one pass of the product over the whole log (terms given: no chunks)
    r = estimate_residual(ulna7, log, gain=200.0, terms=MomentumTerms.compute(ulna7, log.q, log.v))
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
    scale = np.abs(ref).max()
    # chunk seams change nothing: the batch's directional-derivative C^T v (~1e-9) is all
    assert np.abs(res - ref).max() <= 3e-9 * scale
    assert np.abs(res - r).max() <= 1e-12 * scale                  # %.17g round-trips
    np.testing.assert_allclose(force, f.values, rtol=0, atol=1e-11 * np.abs(f.values).max())
    np.testing.assert_allclose(cond, f.condition, rtol=1e-12)
    # no scratch files left: the output and the marker that records its digest
    assert sorted(p.name for p in tmp_path.iterdir()) == [".forceobs-files.json", out.name]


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
    free = bounded_lstsq(A, 2.0 * np.sign(v) + 0.5 * v + 0.1, 2)
    assert np.allclose(free, [2.0, 0.5, 0.1], atol=1e-12)
    # y = 2 sign(v) - v: the viscous bound is active; by hand (sign(v), v correlated on the
    # grid) the best Fc with Fv = 0 is mean(|y|) = 2 - mean(|v|), F0 = 0
    x = bounded_lstsq(A, 2.0 * np.sign(v) - v, 2)
    assert x[1] == 0.0
    assert np.isclose(x[0], 2.0 - np.abs(v).mean(), atol=1e-12) and abs(x[2]) < 1e-12


def _jacobi_eigenvalues_decimal(G: np.ndarray) -> list[float]:
    """Eigenvalues of one symmetric 3x3 (as stored, in binary64) by cyclic Jacobi rotations in
    60-digit decimal arithmetic: exact to ~1e-55 of the norm, independent of LAPACK and the cubic.
    """
    from decimal import Decimal, localcontext

    with localcontext() as ctx:
        ctx.prec = 60
        A = [[Decimal(float(G[i, j])) for j in range(3)] for i in range(3)]
        for _ in range(30):
            off = sum(A[i][j] * A[i][j] for i in range(3) for j in range(3) if i != j)
            if off <= Decimal(10) ** -110 * sum(A[i][i] * A[i][i] for i in range(3)) or off == 0:
                break
            for p, q in ((0, 1), (0, 2), (1, 2)):
                if A[p][q] == 0:
                    continue
                th = (A[q][q] - A[p][p]) / (2 * A[p][q])
                t = (1 if th >= 0 else -1) / (abs(th) + (th * th + 1).sqrt())
                c = 1 / (t * t + 1).sqrt()
                s = t * c
                for k in range(3):
                    A[k][p], A[k][q] = c * A[k][p] - s * A[k][q], s * A[k][p] + c * A[k][q]
                for k in range(3):
                    A[p][k], A[q][k] = c * A[p][k] - s * A[q][k], s * A[p][k] + c * A[q][k]
        return sorted(float(A[i][i]) for i in range(3))


def test_closed_form_eigenvalues_against_known_spectra(rng):
    """R diag(l) R^T with chosen l (well and ill conditioned, repeated, zero) gives back l.

    The product needs the Jacobian condition sqrt(hi/lo) (gated at 20): the solver must be
    backward stable, |error| <= a few eps * hi on every eigenvalue, so the condition is good to
    ~eps * cond^2 relative. Ground truth is the exact spectrum of the stored (rounded) matrix.
    Measured (numpy 2, OpenBLAS unset/Haswell/Prescott): |error| <= 3.6 eps hi, condition
    error <= 2.0 eps cond^2; the bounds below are 10x that.
    """
    from forceobs.observers.wrench import symmetric_eigenvalues

    eps = np.finfo(float).eps
    spectra = np.array([[1.0, 2.0, 3.0], [1e-9, 1.0, 5.0], [2.0, 2.0, 2.0], [0.0, 0.0, 4.0],
                        [0.0, 0.0, 0.0], [0.3, 7.0, 7.0], [1e-3, 1e-3, 10.0], [1e-5, 1.0, 1.0],
                        [2e-6, 0.5, 1.0], [1e-7, 1.0, 2.0], [1e-4, 1.0, 1.000001],
                        [1 / 400, 0.1, 1.0]])
    lam = np.repeat(spectra, 20, axis=0) * rng.uniform(0.1, 10.0, (len(spectra) * 20, 1))
    Rq, _ = np.linalg.qr(rng.normal(size=(len(lam), 3, 3)))
    G = Rq @ (lam[:, :, None] * np.swapaxes(Rq, 1, 2))
    G = 0.5 * (G + np.swapaxes(G, 1, 2))
    ev = symmetric_eigenvalues(G)
    exact = np.array([_jacobi_eigenvalues_decimal(g) for g in G])
    hi = exact[:, 2]
    # rounding G moves the intended spectrum by a few eps * hi as well
    assert np.all(np.abs(exact - lam).max(axis=1) <= 40 * eps * lam[:, 2])
    assert np.all(np.abs(ev - exact).max(axis=1) <= 40 * eps * hi)
    pos = exact[:, 0] > 1e-12 * hi
    cond, got = np.sqrt(hi[pos] / exact[pos, 0]), np.sqrt(ev[pos, 2] / ev[pos, 0])
    assert np.all(np.abs(got / cond - 1) <= 20 * eps * cond ** 2)
    # at the gate and well past it (cond <= 1e3) the condition is good to 1e-9 relative
    near = cond <= 1e3
    assert near.sum() >= 100 and np.abs(got[near] / cond[near] - 1).max() < 1e-9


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
