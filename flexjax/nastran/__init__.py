"""Nastran models in and out (optional extra: `pip install "flexjax[nastran]"`).

`flexjax.read_nastran(deck, matrices=...)` builds a `flexjax.Model` from a
bulk-data deck and the matrices of a SOL 103 run; `flexjax.write_nastran(model,
path)` writes one. Here: the matrices alone. What each card becomes:
`docs/nastran.md`.
"""

from ._matrices import read_matrices as read_matrices, write_h5 as write_h5
