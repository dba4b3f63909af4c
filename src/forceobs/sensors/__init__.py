"""Sensor-based estimators on the same frames and wrench algebra as the observer: :mod:`.ft`
(F/T utilities, thesis 001 sec. 3.2), :mod:`.pair` (cylindrical pair, paper 000),
:mod:`.flange` (compliant flange sensor, paper 002), :mod:`.stewart` (pneumatic Stewart
platform, paper 003). Their rigs' simulators are in :mod:`forceobs.sim.rigs`."""
