"""Linear tools about a trim: state-space models, flight modes, continuous turbulence and flutter."""
