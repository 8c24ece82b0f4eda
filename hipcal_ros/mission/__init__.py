"""Mission constants, time scales and geometry: pure functions over numpy arrays."""
