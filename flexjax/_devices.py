"""How JAX is set up for a job: one device per CPU core, so that a sweep
runs on every core, XLA's classic CPU emitters, and a persistent
compilation cache.

JAX shows a CPU as a single device, and XLA runs one compiled call mostly
on one core: a sweep (whose case axis is sharded over `jax.devices()`)
then leaves the other cores idle (`docs/performance.md`,
`bench_unsteady`, for what the second core gains).
"""

import os
import pathlib
import re
import warnings

import jax
from jax._src import xla_bridge

from ._files import cache_folder

_FLAG = re.compile(r"--xla_force_host_platform_device_count=(\d+)")


def cpu_cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def available_memory_bytes() -> int | None:
    """The memory this machine can give a new allocation without swapping
    (Linux's `MemAvailable`; else the free pages), or `None` if unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def use_cpu_cores(n: int | None = None) -> int:
    """Show the CPU to JAX as `n` devices (default: one per core this
    process may use), so that `flexjax.sweep` shards its cases over all of
    them. Call it right after `import flexjax`, before any JAX computation:
    JAX fixes its devices at the first one. A device count the user set
    already (`XLA_FLAGS=--xla_force_host_platform_device_count=N` or
    `jax_num_cpu_devices`) is kept. Single cases run on one device as
    before. **Returns:** the number of CPU devices JAX will use (with a
    warning where it is too late to change them)."""
    n = cpu_cores() if n is None else int(n)
    if n < 1:
        raise ValueError(f"use_cpu_cores: n = {n}; give at least one device")
    given = _FLAG.search(os.environ.get("XLA_FLAGS", ""))
    if given is not None:
        return int(given.group(1))
    if jax.config.jax_num_cpu_devices >= 0:
        return int(jax.config.jax_num_cpu_devices)
    if xla_bridge.backends_are_initialized():
        have = len(jax.devices("cpu"))
        if have != n:
            warnings.warn(f"use_cpu_cores: JAX has started with {have} CPU device(s); call use_cpu_cores() "
                          "right after `import flexjax`, before any JAX computation, to use "
                          f"{n}", stacklevel=2)
        return have
    jax.config.update("jax_num_cpu_devices", n)
    return n


_EMITTERS = "--xla_cpu_use_fusion_emitters=false"


def compile_with_classic_emitters() -> bool:
    """Have XLA compile CPU code with its classic fusion emitters (jax 0.10's
    MLIR emitters take twice as long to compile a trim and a case, and the
    compiled code runs as fast: the example campaign's 30 cases ran end to
    end in 45 s against 55 s, the 512-gust sweep in 14.3 s against 14.0 s,
    loads equal to 5e-14). A choice the user made in `XLA_FLAGS` is kept,
    and nothing changes once JAX has started. **Returns:** whether the flag
    was set."""
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_cpu_use_fusion_emitters" in flags or xla_bridge.backends_are_initialized():
        return False
    os.environ["XLA_FLAGS"] = f"{flags} {_EMITTERS}".strip()
    return True


COMPILE_CACHE_MIN_SECONDS = 0.5
"""Compilations that take longer than this [s] are kept by
`use_compilation_cache` (JAX's default, 1 s, leaves the trims' solver
pieces out)."""


def use_compilation_cache() -> pathlib.Path | None:
    """Keep compiled code on disk, so that a rerun of a job (a restart, the
    next campaign) loads its trims and sweeps instead of compiling them:
    JAX's persistent compilation cache in `$FLEXJAX_JAX_CACHE`, else
    `$XDG_CACHE_HOME/flexjax/jax`, else `~/.cache/flexjax/jax`
    (`FLEXJAX_JAX_CACHE=off`: none). A folder the user chose already
    (`JAX_COMPILATION_CACHE_DIR` or `jax_compilation_cache_dir`) is kept.
    Entries are keyed by JAX on the program, its shapes, the compiler
    options and the versions, so a stale one is never used; JAX does not
    bound the folder's size: remove it at will. **Returns:** the folder
    (`None` where off)."""
    if jax.config.jax_compilation_cache_dir:
        return pathlib.Path(jax.config.jax_compilation_cache_dir)
    folder = cache_folder("FLEXJAX_JAX_CACHE", "jax")
    if folder is None:
        return None
    jax.config.update("jax_compilation_cache_dir", str(folder))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", COMPILE_CACHE_MIN_SECONDS)
    return folder
