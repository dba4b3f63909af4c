"""The ``forceobs`` command line (:mod:`forceobs.cli.app`), one module per sub-command."""

from forceobs.cli.app import (
    BLAS_THREAD_VARS,
    COMMAND_MODULES,
    UsageError,
    blas_threads_limited,
    build_parser,
    main,
)

__all__ = [
    "BLAS_THREAD_VARS",
    "COMMAND_MODULES",
    "UsageError",
    "blas_threads_limited",
    "build_parser",
    "main",
]
