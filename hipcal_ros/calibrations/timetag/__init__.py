"""The time tagging calibration of section 8.2: corrected times, station delays (plugin.py)."""
