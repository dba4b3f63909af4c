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


def _clean_env():
    import os

    return {k: v for k, v in os.environ.items()
            if k not in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS")}


def test_import_leaves_the_users_threads_alone_and_the_cli_takes_one():
    import subprocess
    import sys

    code = ("import os, forceobs, threadpoolctl\n"
            "assert 'OPENBLAS_NUM_THREADS' not in os.environ\n"
            "from forceobs.cli import blas_threads_limited\n"
            "blas = lambda: [i['num_threads'] for i in threadpoolctl.threadpool_info()"
            " if i['user_api'] == 'blas']\n"
            "before = blas()\n"
            "with blas_threads_limited():\n"
            "    inside = blas()\n"
            "print(max(before), max(inside))\n")
    out = subprocess.run([sys.executable, "-c", code], env=_clean_env(), capture_output=True,
                         text=True, timeout=120, check=True).stdout.split()
    before, inside = int(out[0]), int(out[1])
    assert inside == 1   # the library's default here is one per core (2): the limit made it 1
    assert before >= inside
