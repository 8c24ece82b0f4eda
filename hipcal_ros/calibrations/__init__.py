"""One package per calibration (stage, node shell, report figures, monitor panel, accuracy check)."""
