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
import re
import warnings
from pathlib import Path

from .._errors import ModelError
from ._compat import pynastran

# Cards whose reading executes code in pyNastran (DEQATN equations become Python); flexjax reads none of them.
_UNREAD = ("DEQATN",)


def safe_reader():
    """A pyNastran `BDF` that obeys no header comment, reads no card whose
    parsing runs code (`_UNREAD`), and keeps going past a card it cannot
    parse: such cards are collected in `model.flexjax_parse_errors`
    (`(fields, message)`) for `check_parse_errors`, instead of aborting the
    whole deck."""
    model = pynastran("bdf.bdf").BDF(debug=None)
    model._check_pynastran_header = lambda *args, **kwargs: None  # nothing in a file steers or runs the reader
    model.disable_cards(list(_UNREAD))
    model.flexjax_parse_errors = []
    check_duplicates = model.pop_parse_errors

    def collect():  # pyNastran's own check, less the parse errors, which flexjax judges per card
        model.flexjax_parse_errors.extend(model._stored_parse_errors)
        model._stored_parse_errors, model._iparse_errors = [], 0
        check_duplicates()

    model.pop_parse_errors = collect
    return model


def check_parse_errors(model, origins: dict, strict, printed: str = "") -> list[tuple[str, str, str]]:
    """Judge the cards pyNastran could not parse: one of the `strict` card
    types (what flexjax reads and cannot do without) is a `ModelError`
    naming file, line, card and pyNastran's reason; any other is left out
    with a warning. `printed`: what pyNastran printed while reading (its
    "problem adding [fields]" line of each card, in order: the only place
    it says the card's id). Returns the cards left out, `(name, id,
    where)`."""
    dropped = []
    fields = r"\[\s*'([^']*)'\s*,\s*'?([^',\]]*)"
    problems = re.findall("problem adding " + fields, printed)
    for card, message in model.flexjax_parse_errors:
        text = " ".join("".join(message).split())
        reason = text.split(" card=")[0][-200:]
        said = re.search("card=" + fields, text)  # most messages name the fields; else the printed line does
        name, ident = said.groups() if said else next(
            (problems.pop(i) for i, p in enumerate(problems) if p[0].strip().upper() == str(card).upper()), (card, ""))
        name, ident = str(name).strip().rstrip("*").upper(), str(ident).strip()
        where = origins.get((name, ident), "the deck")
        if name in strict:
            raise ModelError(f"{where}: {name} {ident}: pyNastran cannot parse the card ({reason}); flexjax needs it")
        warnings.warn(f"{where}: {name} {ident} left out: pyNastran cannot parse it ({reason})", stacklevel=3)
        dropped.append((name, ident, where))
    return dropped


def deck_text(paths, origins: dict | None = None) -> str:
    """The text of the files `paths`, in order, with their INCLUDEs in line
    and their pyNastran comments dropped (module docs). `origins`, where
    given, is filled with `{(card name, first field): "file:line"}` of every
    card, for messages."""
    origins = {} if origins is None else origins
    return "\n".join(_text(Path(p), (), origins) for p in paths) + "\n"


def _card_start(line: str) -> tuple[str, str] | None:
    """`(name, first field)` of a line that starts a card, else None."""
    if not line[:1].isalpha():
        return None
    if "," in line[:10]:  # free field
        fields = line.split("$")[0].split(",")
        return fields[0].strip().rstrip("*").upper(), (fields[1].strip() if len(fields) > 1 else "")
    name = line[:8].strip().upper()
    width = 16 if name.endswith("*") else 8
    return name.rstrip("*"), line[8:8 + width].strip()


def _text(path: Path, chain: tuple, origins: dict) -> str:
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
            out.append(_text(target, chain + (path,), origins))
            continue
        start = _card_start(line)
        if start is not None:
            origins.setdefault(start, f"{path}:{i + 1}")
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
