"""A deck's text as pyNastran may read it, made safe: nothing in an input
file is ever executed or obeyed.

pyNastran executes a header comment `$ pyNastran: code-block = ...` of the
file it reads, obeys other `$ pyNastran:` headers (skip cards, change the
format) and executes the Python it makes of a DEQATN equation. So flexjax
never hands pyNastran a file: it reads every file's text itself, drops
every comment line that mentions pyNastran (with a warning naming the file
and line), resolves the `INCLUDE` statements itself and hands pyNastran one
text (`deck_text`), to a reader whose header hook is switched off and
which does not read DEQATN (`safe_reader`). pyNastran then never opens a
file, so it never writes one either (its `pyNastran_crash.bdf` comes from
a failed include).

INCLUDE follows Nastran's rule: a relative path is relative to the folder
of the file that holds the INCLUDE, for one file, for lists and when
nested. The path is quoted (`INCLUDE 'a/b.bdf'`) and may continue over
lines until its closing quote; an unquoted path is one word.
"""

import os
import warnings
from pathlib import Path

from .._errors import ModelError
from ._compat import pynastran

# Cards whose reading executes code in pyNastran (DEQATN equations become Python); flexjax reads none of them.
_UNREAD = ("DEQATN",)


def safe_reader():
    """A pyNastran `BDF` that obeys no header comment and reads no card
    whose parsing runs code (`_UNREAD`)."""
    model = pynastran("bdf.bdf").BDF(debug=None)
    model._check_pynastran_header = lambda *args, **kwargs: None  # nothing in a file steers or runs the reader
    model.disable_cards(list(_UNREAD))
    return model


def deck_text(paths) -> str:
    """The text of the files `paths`, in order, with their INCLUDEs in line
    and their pyNastran comments dropped (module docs)."""
    return "\n".join(_text(Path(p), ()) for p in paths) + "\n"


def _text(path: Path, chain: tuple) -> str:
    path = path.resolve()
    if path in chain:
        raise ModelError(f"INCLUDE {path}: the file includes itself (through {' -> '.join(str(p) for p in chain)})")
    try:
        lines = path.read_text(errors="replace").splitlines()
    except OSError as error:
        raise ModelError(f"Nastran deck {path}: cannot be read ({error.strerror or error})") from None
    out, i = [], 0
    while i < len(lines):
        line = lines[i]
        if line.lstrip().startswith("$"):
            if "pynastran" in line.lower():
                warnings.warn(f"{path}:{i + 1}: a pyNastran comment is dropped unread (reading a deck never obeys or "
                              f"runs its comments): {line.strip()[:60]!r}", stacklevel=4)
            else:
                out.append(line)
            i += 1
            continue
        if line[:7].upper() == "INCLUDE" and (len(line) == 7 or line[7] in " \t'"):
            name, i = _include_name(lines, i, path)
            target = Path(os.path.expanduser(name))
            target = target if target.is_absolute() else path.parent / target
            if not target.is_file():
                raise ModelError(f"{path}:{i}: INCLUDE '{name}': no file {target.resolve()} (a relative path is "
                                 "relative to the folder of the file that includes it)")
            out.append(_text(target, chain + (path,)))
            continue
        out.append(line)
        i += 1
    return "\n".join(out)


def _include_name(lines: list[str], i: int, path: Path) -> tuple[str, int]:
    """The path of the INCLUDE at line `i` and the line after it."""
    spec = lines[i][7:].split("$")[0].strip()
    j = i + 1
    if spec.startswith("'"):
        while spec.count("'") < 2 and j < len(lines):  # continued on the next lines until the closing quote
            spec += lines[j].split("$")[0].strip()
            j += 1
        if spec.count("'") < 2:
            raise ModelError(f"{path}:{i + 1}: INCLUDE {spec}: the path has no closing quote")
        name = spec[1:spec.index("'", 1)]
    else:
        name = spec.split()[0] if spec else ""
    if not name:
        raise ModelError(f"{path}:{i + 1}: INCLUDE without a path")
    return name, j
