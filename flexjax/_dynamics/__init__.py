"""Dynamics: coupling tensors, the one vector field, the integrators and the solve every job shares."""
