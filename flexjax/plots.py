"""Figures of models, loads envelopes and sizing results (matplotlib)."""

from ._apps._plots import (
    correlated_loads as correlated_loads,
    flutter_diagram as flutter_diagram,
    mode_shapes as mode_shapes,
    planform as planform,
    sizing_distribution as sizing_distribution,
    sizing_history as sizing_history,
    spanwise_a_bar as spanwise_a_bar,
    spanwise_envelope as spanwise_envelope,
    turbulence_spectra as turbulence_spectra,
)
