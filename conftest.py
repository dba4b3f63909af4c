"""Loaded by pytest before tests/conftest.py imports numpy: one BLAS thread for the test run.

forceobs' linear algebra is on small matrices, where OpenBLAS threads cost 100x more than they
give on a loaded machine (see src/forceobs/__init__.py); the tests run many such solves.
"""

import os

for _var in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
