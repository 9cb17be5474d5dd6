"""Embedded aircraft models."""

from ._transport import (
    generic_transport as generic_transport,
    transport_aero_correction as transport_aero_correction,
    transport_sections as transport_sections,
    transport_structural_masses as transport_structural_masses,
)
