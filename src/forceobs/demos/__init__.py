"""The papers' experiments reproduced: they drive :mod:`forceobs.sim.rigs` and
:mod:`forceobs.sensors` and write the figures (``forceobs stewart demo``, ``flange demo``,
``pair table``)."""
