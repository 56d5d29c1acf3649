"""I/O layer (above analysis): run configs, HDF5 run archives, exports and positions files."""
