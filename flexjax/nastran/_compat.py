"""pyNastran, imported once, on numpy 1.26 to 2.4.

pyNastran 1.4.1 (the current release) pins numpy < 2, and its bulk-data
reader binds `np.in1d` when it is imported, which numpy 2.4 removed
(`np.isin` is the same function under its new name). The alias exists
only while pyNastran's modules are imported, and is removed again, so the
user's numpy is left as it was. With it, every card,
matrix and field writer flexjax uses reads and writes the same under
numpy 2.4.6 as under 1.26 (checked with the example deck); nothing else
of numpy is touched. `pip install "flexjax[nastran]"` resolves numpy 1.26
because of the pin; on a numpy 2 environment install pyNastran with
`pip install --no-deps pyNastran cpylog docopt-ng colorama`.
"""

import importlib

import numpy as np


def pynastran(module: str):
    """The pyNastran module `module` (e.g. "bdf.bdf"), with a message naming
    the extra when pyNastran is missing."""
    added = not hasattr(np, "in1d")
    if added:
        np.in1d = np.isin
    try:
        return importlib.import_module(f"pyNastran.{module}")
    except ImportError:
        raise ImportError('Nastran import and export need pyNastran: pip install "flexjax[nastran]"') from None
    finally:
        if added:
            del np.in1d
