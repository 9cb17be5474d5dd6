"""Aerodynamic matrices computed once: an on-disk cache by content.

The DLM and the rational function fits are most of a campaign's set-up
(tens of Mach numbers, each a matrix per reduced frequency, and a fit per
mass case and Mach number), and the same inputs give the same results on
every run. `vlm_aic` and `dlm_aic` keep each result in a cache folder under
a key that hashes exactly what panelaero is given (the panel geometry in
its axes, relative to the grid's corner, so that the panels of every mass
case share it; the Mach number, the reduced frequencies), the kind of
matrix, panelaero's version and this cache's `FORMAT`; `fit_model_rfa`
keeps its fit under a key of what it fits and every setting of the fit
(`fit_key`: exact, but for the inputs computed from the model, which are
rounded to 6e-5 of their largest value so that their round-off, which
changes with the core count, reads the same fit). Any other change of an
input is another key; an entry is never trusted beyond its key.

- Folder: `$FLEXJAX_AERO_CACHE`, else `$XDG_CACHE_HOME/flexjax/aero`, else
  `~/.cache/flexjax/aero`. `FLEXJAX_AERO_CACHE=off` bypasses the cache
  (nothing read or written).
- Size: at most `$FLEXJAX_AERO_CACHE_MAX_GB` (default `MAX_GB`); after a
  write, the least recently used entries are removed until it fits.
- Safe under concurrent runs: an entry is written to a new temporary file
  (`O_EXCL`) and renamed into place, so a reader sees a whole entry or none;
  two runs that compute one entry both rename the same content.
- Safe to read: entries are `.npy` (one matrix) or `.npz` files (named
  arrays), read with `allow_pickle=False`.
  A damaged entry is warned of, computed afresh and replaced. A folder that
  cannot be written is warned of once; the results are then computed as
  without a cache.
"""

import hashlib
import os
import pathlib
import warnings
import zipfile
from collections.abc import Callable
from importlib.metadata import version

import numpy as np

from .._files import cache_folder as user_cache_folder, exclusive_file

FORMAT = 1
"""The layout of an entry; part of every key."""

_SUFFIXES = (".npy", ".npz")

MAX_GB = 4.0
"""The default size bound of the cache folder [GB]."""

_PANELAERO = version("panelaero")
_warned: set[str] = set()


def cache_folder() -> pathlib.Path | None:
    """The cache folder, or `None` where `FLEXJAX_AERO_CACHE=off`."""
    return user_cache_folder("FLEXJAX_AERO_CACHE", "aero")


def entry_key(kind: str, inputs: dict, mach: float, k_per_m=None) -> str:
    """The hash of everything that determines a matrix: `kind` ("vlm",
    "dlm"), panelaero's `inputs` (its aerogrid), `mach`, `k_per_m` [1/m],
    panelaero's version and `FORMAT`."""
    h = hashlib.blake2b(digest_size=20)
    h.update(f"flexjax-aero {FORMAT} {kind} panelaero {_PANELAERO}".encode())
    _update(h, inputs)
    h.update(np.float64(mach).tobytes())
    if k_per_m is not None:
        _update(h, {"k": np.atleast_1d(k_per_m)})
    return h.hexdigest()


FIT_KEY_BITS = 14
"""The resolution of a fit's derived inputs in its key: each array to
`2**-FIT_KEY_BITS` (6e-5) of the power of two above its largest value."""


def fit_key(kind: str, arrays: dict, settings: dict, derived: dict | None = None) -> str:
    """The hash of a fit: `kind` and the version of its method, the
    `arrays` it fits (complex or real; exactly), the `derived` arrays (to
    `FIT_KEY_BITS`) and its `settings` (numbers and strings), with
    `FORMAT`.

    `derived`: inputs that are themselves results (pressure rows and input
    directions from the mode shapes, matrices given): their last bits
    change with XLA's thread count and LAPACK's blocking, and the
    minimum-state fit amplifies such round-off to tens of percent in its
    coefficients, so an exact key would miss on another core count and a
    sweep resumed there would be refused as another. Rounded, round-off
    (1e-16 to 1e-12 of the values) hits, and a change of an input that
    moves the fit by more than about 6e-5, far below a fit's error, misses.
    A value on a rounding boundary may still miss (refitted: safe)."""
    h = hashlib.blake2b(digest_size=20)
    h.update(f"flexjax-fit {FORMAT} {kind}".encode())
    _update(h, arrays)
    if derived:
        h.update(f"|derived to {FIT_KEY_BITS} bits".encode())
        _update(h, {name: _rounded(value) for name, value in derived.items()})
    h.update(repr(sorted((name, repr(value)) for name, value in settings.items())).encode())
    return h.hexdigest()


def _rounded(a) -> np.ndarray:
    """`a` (real and imaginary parts) as integers in units of
    `2**-FIT_KEY_BITS` of the power of two above its largest magnitude."""
    x = np.ascontiguousarray(a)
    x = x.view(np.float64) if np.iscomplexobj(x) else x.astype(np.float64)
    top = float(np.max(np.abs(x), initial=0.0))
    scale = 2.0 ** np.ceil(np.log2(top)) if top > 0 else 1.0
    return np.round(x * (2.0**FIT_KEY_BITS / scale)).astype(np.int64)


def _update(h, arrays: dict) -> None:
    """Feed named arrays to a hash: name, dtype, shape and bytes of each."""
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        if a.dtype != np.int64:
            a = a.astype(np.complex128 if np.iscomplexobj(a) else np.float64, copy=False)
        h.update(f"|{name}{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())


def cached(kind: str, key: str, compute: Callable[[], np.ndarray]) -> np.ndarray:
    """The entry `key` of the cache, else `compute()`, stored under it."""
    return _cached(kind, key, compute, ".npy")


def cached_arrays(kind: str, key: str, compute: Callable[[], dict]) -> dict:
    """The entry `key` (named arrays) of the cache, else `compute()` (a dict
    of arrays), stored under it."""
    return _cached(kind, key, compute, ".npz")


def _cached(kind: str, key: str, compute: Callable, suffix: str):
    folder = cache_folder()
    if folder is None:
        return compute()
    path = folder / f"{kind}-{key}{suffix}"
    try:
        value = _read(path)
    except (FileNotFoundError, NotADirectoryError, PermissionError):
        value = None  # no entry (or no folder to read): computed, and stored if the folder can be written
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as error:
        value = None
        warnings.warn(f"aerodynamic cache: {path} is damaged ({error}); computed afresh and replaced",
                      stacklevel=4)
    if value is not None:
        _touch(path)
        return value
    value = compute()
    _store(folder, path, value)
    return value


def _read(path: pathlib.Path) -> np.ndarray | dict:
    if path.suffix == ".npy":
        return np.load(path, allow_pickle=False)
    with np.load(path, allow_pickle=False) as entry:
        return {name: entry[name] for name in entry.files}  # every array read (and its CRC checked) here


def _touch(path: pathlib.Path) -> None:
    """Mark an entry used (its time orders the removal of old entries)."""
    try:
        os.utime(path)
    except OSError:
        pass


def _store(folder: pathlib.Path, path: pathlib.Path, value: np.ndarray | dict) -> None:
    tmp = None
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tmp = exclusive_file(path, ".partial")
        with open(tmp, "wb") as f:
            if isinstance(value, dict):
                np.savez(f, **value)
            else:
                np.save(f, value, allow_pickle=False)
        os.replace(tmp, path)
        tmp = None
        _evict(folder, _max_bytes())
    except OSError as error:
        if str(folder) not in _warned:
            _warned.add(str(folder))
            warnings.warn(f"aerodynamic cache: cannot write to {folder} ({error}); the matrices are computed "
                          "without it (set FLEXJAX_AERO_CACHE to a writable folder, or to off)", stacklevel=4)
    finally:
        if tmp is not None:
            tmp.unlink(missing_ok=True)


def _max_bytes() -> float:
    try:
        return float(os.environ.get("FLEXJAX_AERO_CACHE_MAX_GB", MAX_GB)) * 1e9
    except ValueError:
        return MAX_GB * 1e9


def _evict(folder: pathlib.Path, max_bytes: float) -> None:
    """Remove the least recently used entries until the folder's entries
    hold at most `max_bytes` (the newest entry stays, however large)."""
    entries = []
    for path in (p for p in folder.iterdir() if p.suffix in _SUFFIXES):
        try:
            stat = path.stat()
        except FileNotFoundError:  # removed by another run meanwhile
            continue
        entries.append((stat.st_mtime, stat.st_size, path))
    entries.sort()
    total = sum(size for _, size, _ in entries)
    for _, size, path in entries[:-1]:
        if total <= max_bytes:
            break
        path.unlink(missing_ok=True)
        total -= size
