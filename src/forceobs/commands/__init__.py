"""Sub-commands of the ``forceobs`` CLI: one module each, with ``register(subparsers)``."""

#: Help of every ``--torque-hold`` option (observe, identify, sweep).
TORQUE_HOLD_HELP = ("how torque sample k acts: held over [t_k, t_k+1) as controllers apply it "
                    "(zoh, the default) or a measured sample, linear between samples (linear)")
