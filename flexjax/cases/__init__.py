"""Load cases: equinox Modules that define the initial state and loads."""

from ._base import AbstractCase as AbstractCase
from ._free_flight import FreeFlight as FreeFlight
