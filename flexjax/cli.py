"""The `flexjax` command line (`python -m flexjax`, or the `flexjax` script)."""

from ._apps._cli import main as main
