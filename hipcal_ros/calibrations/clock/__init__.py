"""The on-board clock calibration of section 8.2: per-orbit OBT models (plugin.py)."""
