"""One BLAS thread unless the user chose otherwise (imported first by ``forceobs/__init__``).

forceobs' dense linear algebra is on small matrices (Gram matrices of ~100 columns, 3x3 and 6x6
stacks), where OpenBLAS threads cost more than they give -- 100-400x more on a loaded machine (a
700 x 75 Gram matrix: 50 ms threaded, 0.2 ms on one thread). It takes effect when forceobs is
imported before numpy (the CLI, ``python -m forceobs``); scripts that import numpy first can set
``OPENBLAS_NUM_THREADS=1`` themselves.
"""

import os

for _var in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
