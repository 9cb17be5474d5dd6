"""Figures of models, loads envelopes and sizing results (matplotlib)."""

from ._apps._plots import (
    correlated_loads as correlated_loads,
    mode_shapes as mode_shapes,
    planform as planform,
    sizing_distribution as sizing_distribution,
    sizing_history as sizing_history,
    spanwise_envelope as spanwise_envelope,
)
