"""The package version (also in `pyproject.toml`), part of a sweep's identity."""

__version__ = "0.2.0"
