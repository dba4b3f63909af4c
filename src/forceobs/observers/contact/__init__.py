"""Contact anywhere on the arm: detection, isolation, localization and force (issue 15)."""
