"""The errors flexjax raises on bad input. Every one is a `FlexjaxError`:
the command line turns them into one line on stderr and a non-zero exit."""


class FlexjaxError(Exception):
    """Base of flexjax's own errors; the message says what is wrong and how to fix it."""


class ModelError(FlexjaxError, ValueError):
    """A model field holds data flexjax cannot use.

    The message names the field (as its HDF5 path, e.g. `structure/mass[3]`) and
    says what is wrong and how to fix it.
    """


class InputError(FlexjaxError, ValueError):
    """An argument is out of its range (an altitude outside the atmosphere, a
    negative time step, a gust alleviation factor outside (0, 1]); the message
    names the argument, its value and the range."""


class FileConflictError(FlexjaxError, OSError):
    """A write would destroy data it does not own (another group in the
    file, a sweep of other cases), or another process holds the file."""


class SweepMismatchError(FlexjaxError, ValueError):
    """A sweep file holds a sweep of other cases or settings; resuming would
    mix results. The message names what differs and how to start afresh."""
