"""``forceobs live``: the observer beside a running robot, sample by sample (docs/live.md)."""
