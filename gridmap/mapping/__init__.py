"""Robot-centric probabilistic elevation mapping (ANYbotics/elevation_mapping's method)."""
