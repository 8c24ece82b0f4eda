"""The orbit events calibration: apogee/perigee/eclipse events and orbit numbers (plugin.py)."""
