"""Batch runs: the engine (items stacked by content, one function mapped over them), `sweep` (cases vmapped
in chunks over a device mesh, streamed to HDF5, resumable), the envelope and the sweep file reader."""
