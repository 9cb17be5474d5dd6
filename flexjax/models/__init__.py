"""Embedded aircraft models."""

from ._transport import generic_transport as generic_transport
