"""Errors raised on bad model data."""


class ModelError(ValueError):
    """A model field holds data flexjax cannot use.

    The message names the field (as its HDF5 path, e.g. `structure/mass[3]`) and
    says what is wrong and how to fix it.
    """
