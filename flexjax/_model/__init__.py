"""The model: structure, stiffness, free-free modes, panels, splines, stations, control setup, validation and
the HDF5 model file."""
