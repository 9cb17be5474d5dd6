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
- Links and permissions: a write to a symbolic link writes the file it
  points to and leaves the link a link (`written_file`); a read-only file
  is refused, not replaced; the lock and temporary files are created with
  `O_EXCL`/`O_NOFOLLOW`, so a link planted in their place is never followed.
  The lock of a file is that of the file the name resolves to, and a
  second lock is keyed on the file's identity (`identity_lock`), so two
  sweeps on one file through two names, links or hard links, exclude each
  other.
"""

import contextlib
import errno
import os
import pathlib
import shutil
import stat
import tempfile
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


def cache_folder(variable: str, name: str) -> pathlib.Path | None:
    """A cache folder of flexjax: `$variable`, else
    `$XDG_CACHE_HOME/flexjax/<name>`, else `~/.cache/flexjax/<name>`;
    `None` where `$variable` is `off` (or 0, false, no)."""
    value = os.environ.get(variable, "").strip()
    if value.lower() in ("off", "0", "false", "no"):
        return None
    if value:
        return pathlib.Path(value).expanduser()
    return pathlib.Path(os.environ.get("XDG_CACHE_HOME") or pathlib.Path.home() / ".cache") / "flexjax" / name


def resolved(path: str | os.PathLike) -> pathlib.Path:
    """`path`, or the file a symbolic link there points to."""
    path = pathlib.Path(path)
    return path.resolve() if path.is_symlink() else path


def written_file(path: str | os.PathLike) -> pathlib.Path:
    """The file a write to `path` changes: `path`, or the file a symbolic
    link there points to (resolved, so that the link stays a link). An
    existing file that this process may not write, or that nobody may
    (no write bit: made read-only on purpose, which a superuser could still
    write), is refused (`FileConflictError`): flexjax does not replace a
    read-only file."""
    path = pathlib.Path(path)
    target = resolved(path)
    if target.exists() and (not os.access(target, os.W_OK) or not target.stat().st_mode & 0o222):
        raise FileConflictError(f"{path} is read-only{'' if target == path else f' (link to {target})'}; flexjax "
                                "does not replace it. Make it writable, or write to another file")
    return target


def exclusive_file(beside: pathlib.Path, suffix: str) -> pathlib.Path:
    """A new, empty file of a unique name in the folder of `beside`, created
    with `O_EXCL` (never a file or link that was there)."""
    handle, name = tempfile.mkstemp(prefix=f".{beside.name}.", suffix=suffix, dir=beside.parent)
    os.close(handle)
    return pathlib.Path(name)


def replace_with(tmp: pathlib.Path, path: pathlib.Path) -> None:
    """Rename the complete `tmp` over `path`, keeping the permission bits of
    the file it replaces (a new file gets those `umask` allows)."""
    try:
        mode = path.stat().st_mode & 0o7777
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        mode = 0o666 & ~umask
    os.chmod(tmp, mode)
    os.replace(tmp, path)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[pathlib.Path]:
    """A new temporary file beside the file `path` names (`written_file`),
    renamed over it when the block ends without an exception (and removed
    when it raises)."""
    path = written_file(path)
    tmp = exclusive_file(path, ".partial")
    try:
        yield tmp
        replace_with(tmp, path)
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


@contextlib.contextmanager
def open_for_writing(path: str | os.PathLike, **kwargs) -> Iterator[h5py.File]:
    """`h5py.File(path, "a")`, as a context, with a clear error where
    another process holds the file, and refused (`FileConflictError`) where
    the file reaches outside itself (`outside_links`): a write there would
    change other files.

    The walk over the file's objects is skipped where this process has
    checked or written the file and it is unchanged since (the same inode,
    size and times), so that a campaign's later writers (the envelope, the
    export) do not walk the sweep's tens of thousands of datasets again."""
    key = str(resolved(path))
    before = _stat_signature(key)  # (before opening: HDF5 marks a file it opens for writing)
    unchanged = before is not None and _CHECKED.get(key) == before
    try:
        f = h5py.File(path, "a", **kwargs)
    except OSError as error:
        if held_elsewhere(error):
            raise FileConflictError(
                f"{path} is open in another process (a second sweep, or a notebook reading it): close it "
                "there and run again. A running sweep's progress is in its .progress.json file "
                "(flexjax.sweep_progress)") from None
        raise
    try:
        with f:
            if not unchanged:
                try:
                    outside = outside_links(f)
                except (RuntimeError, OSError) as error:  # HDF5's visitors on structure it cannot follow
                    raise FileConflictError(
                        f"{path} is damaged ({' '.join(str(error).split())[:120]}): its structure refers to data "
                        "it does not hold (a write stopped by a full disk?). flexjax does not write into it; "
                        "what it holds may still be read. Rerun into a new file") from None
                if outside:
                    raise FileConflictError(f"{path} reaches outside itself ({'; '.join(outside[:3])}): flexjax "
                                            "writes only into files that hold their own data. Write to another file")
            yield f
    except OSError as error:
        if error.errno not in _NO_SPACE:
            raise
        raise FileConflictError(f"{path}: the disk is full (or the file size limit reached) while writing it "
                                f"({os.strerror(error.errno)}); the write did not complete and the file may now be "
                                "damaged. Free space and rerun into a new file") from None
    _CHECKED[key] = _stat_signature(key)


_NO_SPACE = {errno.ENOSPC, errno.EFBIG, getattr(errno, "EDQUOT", errno.ENOSPC)}


# Files this process has checked or written, with their `_stat_signature` then.
_CHECKED: dict[str, tuple] = {}


def _stat_signature(path: str) -> tuple | None:
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns


def outside_links(f: h5py.File) -> list[str]:
    """The objects of the file `f` that lead outside it: external links,
    and datasets whose data lie in external files (HDF5's external
    storage), each as 'name: what'. Walks the links and then the objects
    (each once, whatever the hard links) with HDF5's own visitors, opening
    only the datasets' creation properties."""
    found = []

    def link(name: bytes, info) -> None:
        if info.type == h5py.h5l.TYPE_EXTERNAL:
            target = f.get(name.decode(), getlink=True)
            found.append(f"/{name.decode()}: a link to {target.filename}:{target.path}")

    def stored(name: bytes, info) -> None:
        if info.type == h5py.h5o.TYPE_DATASET:
            external = h5py.h5d.open(f.id, name).get_create_plist().get_external_count()
            if external:
                found.append(f"/{name.decode()}: data stored in {f[name.decode()].external[0][0]!r}")

    f.id.links.visit(link, info=True)
    h5py.h5o.visit(f.id, stored, info=True)
    return found


@contextlib.contextmanager
def writer_lock(path: str | os.PathLike) -> Iterator[None]:
    """An exclusive lock on `path` for one writing process, held on the hidden
    side file `.<name>.lock` (kept; the lock itself is released by the
    operating system when the process ends, however it ends). Independent
    of HDF5's own file locking, which a user may have turned off
    (`HDF5_USE_FILE_LOCKING=FALSE`). The name is that of the file a link
    resolves to; a second name of the same file (a hard link) is caught by
    `identity_lock`, which a writer takes once the file exists."""
    path = written_file(path)
    with _locked(path.with_name(f".{path.name}.lock"), path):
        yield


@contextlib.contextmanager
def identity_lock(path: str | os.PathLike) -> Iterator[None]:
    """An exclusive lock on the existing file `path` by its identity (device
    and inode), so that two names of one file (hard links, or a folder
    mounted twice) still exclude each other's writers on this machine.

    Held on `<device>-<inode>.lock` in a folder of this user's own
    (`<tmp>/flexjax-locks-<uid>`, mode 0700, refused if another user owns
    it or others may write it); the lock files are kept (an unlink would race
    with a process that just opened one) and are empty but for the holder's
    process id. Across machines, the name lock of `writer_lock` is the
    guard. Rejected: a lock on the HDF5 file itself, which would conflict
    with HDF5's own `flock` (emulated with `fcntl` locks on network
    filesystems, which a second descriptor of the same process drops)."""
    identity = os.stat(path)
    folder = _lock_folder()
    if folder is None:
        yield
        return
    with _locked(folder / f"{identity.st_dev}-{identity.st_ino}.lock", pathlib.Path(path)):
        yield


SPACE_MARGIN = 1.2
"""Free space a write needs, as a multiple of what it writes (HDF5's own
structure, the models and names beside the data)."""


def check_space(path: str | os.PathLike, need_bytes: float | int, what: str) -> None:
    """Refuse (`FileConflictError`) a write of about `need_bytes` into
    `path` where its filesystem has less than `SPACE_MARGIN` times that
    free: HDF5 stopped by a full disk leaves the file damaged and its own
    state broken for the rest of the process, so a write that cannot fit
    does not start."""
    folder = resolved(path).parent
    try:
        free = shutil.disk_usage(folder if folder.exists() else pathlib.Path.cwd()).free
    except OSError:  # unknown: HDF5's own error decides
        return
    if free < SPACE_MARGIN * need_bytes:
        raise FileConflictError(f"{path}: {what} needs about {need_bytes / 1e6:.4g} MB, and its disk has "
                                f"{free / 1e6:.4g} MB free; free space (or write elsewhere) and run again")


def _lock_folder() -> pathlib.Path | None:
    """This user's private folder of identity locks (`None` off POSIX)."""
    if not hasattr(os, "getuid"):
        return None
    folder = pathlib.Path(tempfile.gettempdir()) / f"flexjax-locks-{os.getuid()}"
    with contextlib.suppress(FileExistsError):
        os.mkdir(folder, 0o700)
    info = os.lstat(folder)
    if not stat.S_ISDIR(info.st_mode) or info.st_uid != os.getuid() or info.st_mode & 0o022:
        raise FileConflictError(f"{folder}, flexjax's folder of file locks, is not a private folder of this user (a "
                                "link, another user's, or writable by others); remove it and run again")
    return folder


@contextlib.contextmanager
def _locked(lock: pathlib.Path, path: pathlib.Path) -> Iterator[None]:
    """`flock` of the side file `lock` (never followed through a link) for
    writing `path`; `FileConflictError` naming the holder where another
    process has it."""
    try:
        import fcntl
    except ImportError:  # not POSIX: HDF5's own file locking is the only guard
        yield
        return
    try:
        descriptor = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
    except OSError as error:
        if error.errno != errno.ELOOP:
            raise
        raise FileConflictError(f"{lock}, the lock file of {path}, is a symbolic link; flexjax does not follow "
                                "it. Remove the link and run again") from None
    with open(descriptor, "a+") as handle:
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
