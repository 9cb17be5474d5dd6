"""Writes that cannot destroy data.

- A whole file (`save_model`, the demo's results) is written to a temporary
  file beside its target and renamed over it once complete (`atomic_path`):
  an interrupted write leaves the previous file as it was.
- A file is overwritten only if it holds nothing but the groups the writer
  owns (`check_overwrite`): a model saved over a results file is refused.
- A group added to an existing file (a case's results, an envelope, a
  sizing result) is written under a temporary name and moved into place once
  complete (`replaced_group`): the previous group stays whole until then.
- A writer that keeps a file open (a sweep) holds a lock on it
  (`writer_lock`), and a file another process holds gives one clear error
  (`open_for_writing`), not h5py's `BlockingIOError`.
"""

import contextlib
import errno
import os
import pathlib
from collections.abc import Iterator

import h5py

from ._errors import FileConflictError, InputError


def group_name(name: str, what: str) -> str:
    """`name` as the name of one HDF5 group inside its parent: names are
    data, never paths. Refused (`InputError`, naming `what`): an empty name,
    '.' or '..', and any name with '/' or a NUL character, which HDF5 would
    take as a path (`"/sweep"` would name the file's sweep, not a case)."""
    text = str(name)
    if not text or text in (".", "..") or "/" in text or "\0" in text:
        raise InputError(f"{what} = {text!r}: a name here is one HDF5 group name, not a path: no '/', no NUL "
                         "character, not empty, '.' or '..' (e.g. 'gust_H30')")
    return text


def check_overwrite(path: str | os.PathLike, owned: set[str], *, overwrite: bool, writer: str) -> None:
    """Refuse to replace `path` if it holds top-level groups other than `owned`.

    A file that is not HDF5 is refused too. `overwrite=True` skips the check.
    """
    path = pathlib.Path(path)
    if overwrite or not path.exists():
        return
    try:
        with h5py.File(path, "r") as f:
            foreign = sorted(set(f.keys()) - owned)
    except OSError:
        raise FileConflictError(f"{path} exists and is not an HDF5 file {writer} wrote; {writer} would destroy it. "
                                "Write to a new file, or pass overwrite=True") from None
    if foreign:
        raise FileConflictError(
            f"{path} holds {', '.join('/' + g for g in foreign)} besides what {writer} writes, and {writer} "
            "would delete it. Write to a new file, or pass overwrite=True to replace the whole file")


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[pathlib.Path]:
    """A temporary path beside `path`, renamed to `path` when the block ends
    without an exception (and removed when it raises)."""
    path = pathlib.Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.partial")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def replaced_group(f: h5py.Group, name: str) -> Iterator[h5py.Group]:
    """A new group to fill, which replaces group `name` of `f` (if any) only
    once the block ends without an exception."""
    tmp = f"{name}.partial"
    if tmp in f:  # left by an interrupted write
        del f[tmp]
    group = f.create_group(tmp)
    try:
        yield group
    except BaseException:
        del f[tmp]
        raise
    if name in f:
        del f[name]
    f.move(tmp, name)


def held_elsewhere(error: OSError) -> bool:
    """Whether h5py's `error` on opening a file means another process holds
    it: HDF5's file lock (`BlockingIOError`, "unable to lock file"), or a
    file open for writing. (Not a damaged file: its message says "sblock",
    which holds "lock" too.)"""
    text = str(error).lower()
    return isinstance(error, BlockingIOError) or "unable to lock file" in text or "already open" in text


def damaged(error: OSError) -> bool:
    """Whether h5py's `error` on opening a file means the file is damaged:
    truncated, or not an HDF5 file at all."""
    text = str(error).lower()
    return "truncated file" in text or "file signature not found" in text or "bad object header" in text


def open_for_writing(path: str | os.PathLike, **kwargs) -> h5py.File:
    """`h5py.File(path, "a")`, with a clear error where another process holds the file."""
    try:
        return h5py.File(path, "a", **kwargs)
    except OSError as error:
        if held_elsewhere(error):
            raise FileConflictError(
                f"{path} is open in another process (a second sweep, or a notebook reading it): close it "
                "there and run again. A running sweep's progress is in its .progress.json file "
                "(flexjax.sweep_progress)") from None
        raise


@contextlib.contextmanager
def writer_lock(path: str | os.PathLike) -> Iterator[None]:
    """An exclusive lock on `path` for one writing process, held on the hidden
    side file `.<name>.lock` (kept; the lock itself is released by the operating system when the process
    ends, however it ends). Independent of HDF5's own file locking, which a
    user may have turned off (`HDF5_USE_FILE_LOCKING=FALSE`)."""
    path = pathlib.Path(path)
    lock = path.with_name(f".{path.name}.lock")
    try:
        import fcntl
    except ImportError:  # not POSIX: HDF5's own file locking is the only guard
        yield
        return
    with open(lock, "a+") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as error:
            if error.errno not in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                raise
            handle.seek(0)
            owner = handle.read().strip() or "another process"
            raise FileConflictError(f"{path} is being written by {owner}; wait for it to finish or stop it. "
                                    "Its progress is in the .progress.json file beside it "
                                    "(flexjax.sweep_progress)") from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"process {os.getpid()}")
        handle.flush()
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


MODEL_GROUPS = {"structure", "modes", "stiffness", "aero", "stations", "control_setup"}
"""The groups a model file holds (`flexjax.save_model`); a file with others
is not overwritten by a model without `overwrite=True`."""


def decoded(data) -> tuple[str, ...]:
    """HDF5 strings (bytes or str) as a tuple of `str`."""
    return tuple(x.decode() if isinstance(x, bytes) else str(x) for x in data)
