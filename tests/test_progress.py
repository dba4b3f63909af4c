"""Progress bars cover the whole of a long command: they end full, whatever stops the work."""

from __future__ import annotations

import tqdm as tqdm_module

from forceobs.identification.excitation import design_excitation


class _Recorder(tqdm_module.tqdm):
    bars: list[_Recorder] = []

    def __init__(self, *a, **k):
        k["disable"] = False
        k["file"] = open("/dev/null", "w")  # noqa: SIM115
        super().__init__(*a, **k)
        _Recorder.bars.append(self)


def test_excite_bar_ends_full_when_the_optimiser_stops_early(monkeypatch, ulna7):
    monkeypatch.setattr(tqdm_module, "tqdm", _Recorder)
    _Recorder.bars.clear()
    # 300 iterations asked: one harmonic per joint converges long before
    design_excitation(ulna7, period=2.0, harmonics=1, samples=20, maxiter=300,
                      self_collision=False, floor=None, progress=True)
    (bar,) = _Recorder.bars
    assert bar.total >= 300 and bar.n == bar.total
