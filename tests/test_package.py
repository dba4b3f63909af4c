"""The public API: every exported name resolves, the list is sorted, the import is light."""

from __future__ import annotations

import subprocess
import sys

import forceobs


def test_all_names_resolve_and_are_sorted():
    assert forceobs.__all__ == sorted(forceobs.__all__)
    for name in forceobs.__all__:
        assert getattr(forceobs, name) is not None, name
    assert set(forceobs.__all__) <= set(dir(forceobs))


def test_plain_import_does_not_load_the_heavy_parts():
    code = ("import sys, forceobs; heavy = [m for m in ('meshcat', 'casadi', 'matplotlib', "
            "'dask', 'forceobs.sim', 'forceobs.viz') if m in sys.modules]; print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
