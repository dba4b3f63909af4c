"""Sub-commands of the ``forceobs`` CLI: one module each, with ``register(subparsers)``."""
