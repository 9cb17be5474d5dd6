"""Test set-up: strict JAX numerics, runtime shape checks, a persistent
compilation cache, and the few shared models the tests fly.

- Two CPU devices, so that sharding is exercised without a GPU; XLA's
  backend at optimisation level 0 (compiling is most of the suite's time).
- float64, strict dtype promotion, rank promotion raises: an implicit
  broadcast or a silent float32 is a bug.
- Runtime jaxtyping checks (beartype) of every annotated flexjax function
  and Module: a wrong shape fails where it enters.
- A persistent compilation cache (`FLEXJAX_TEST_CACHE`, default
  `~/.cache/flexjax/jax`): a second run of the suite compiles almost
  nothing. JAX does not cache executables that hold host callbacks, which
  equinox's runtime checks (`eqx.error_if`, inside diffrax) are by default;
  `EQX_ON_ERROR=nan` turns those into NaN outputs instead, which flexjax's
  own checks then report (a NaN trajectory raises `SimulationError`), so the
  solves are cached too.
"""

import gc
import os
import pathlib

# LLVM without its expensive passes and XLA's classic fusion emitters: the suite is mostly compilation
# (measured: 20 % less time for the demo's test without the passes; on jax 0.10 the MLIR fusion emitters
# double the compile time of a trim and a case, 9.3 s against 4.3 s), and the tests' solves are short.
os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count=2 --xla_backend_optimization_level=0 "
                      "--xla_llvm_disable_expensive_passes=true --xla_cpu_use_fusion_emitters=false")
os.environ.setdefault("EQX_ON_ERROR", "nan")  # before equinox is imported

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from jaxtyping import install_import_hook  # noqa: E402

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")
jax.config.update("jax_numpy_rank_promotion", "raise")
CACHE = pathlib.Path(os.environ.get("FLEXJAX_TEST_CACHE", pathlib.Path.home() / ".cache" / "flexjax" / "jax"))
jax.config.update("jax_compilation_cache_dir", str(CACHE))
# The tests' aerodynamic matrices in a cache of their own, beside the compiled code (not the user's).
os.environ.setdefault("FLEXJAX_AERO_CACHE", str(CACHE.parent / "aero-tests"))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.2)
jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)

with install_import_hook("flexjax", "beartype.beartype"):
    import flexjax  # noqa: E402

MACH = 0.5  # the flight condition of the shared trims: Mach 0.5 at sea level


def _memory_maps() -> tuple[int, int]:
    """`(maps in use, the kernel's limit)`; `(0, 1)` where /proc has neither."""
    try:
        with open(f"/proc/{os.getpid()}/maps") as f:
            used = sum(1 for _ in f)
        with open("/proc/sys/vm/max_map_count") as f:
            return used, int(f.read())
    except OSError:
        return 0, 1


# The test files that take longest, longest first: pytest-xdist hands out whole files in collection
# order, so starting with these leaves the short ones to fill both workers at the end (measured: with
# alphabetical order one worker ran four minutes longer than the other).
LONGEST_FIRST = ("test_sensitivity.py", "test_sizing.py", "test_cli.py", "test_cli_campaign.py",
                 "test_linear.py", "test_flutter.py",
                 "test_sweep.py", "test_nastran.py", "test_control.py", "test_loads.py", "test_unsteady.py", "test_eom.py",
                 "test_transport.py")


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: a file keeps its order


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_code():
    """Free compiled code after a test module once the process holds more
    than half the memory maps the kernel allows. XLA's CPU executables stay
    memory-mapped while cached (thousands of maps for a gradient through a
    simulation); the whole suite in one process would pass
    `vm.max_map_count` (65530 by default) and abort inside a later
    compilation. Freeing only when needed keeps the compiled functions the
    modules share (trims, cases of the shared models); the persistent cache
    makes reloading the others cheap."""
    yield
    used, limit = _memory_maps()
    if used > limit // 2:
        jax.clear_caches()
        gc.collect()


@pytest.fixture(scope="session")
def transport():
    """The embedded default model (40 modes, default panels)."""
    return flexjax.models.generic_transport()


@pytest.fixture(scope="session")
def coarse():
    """The transport with coarse panels and 8 modes: the model the flight,
    loads and sweep tests share."""
    return flexjax.models.generic_transport(aero_mesh="coarse", n_modes=8)


@pytest.fixture(scope="session")
def coarse_condition(coarse):
    """Mach 0.5 at sea level, 1 g, with the example drag correction."""
    return flexjax.FlightCondition(coarse, MACH, 0.0,
                                   extra_loads=flexjax.models.transport_aero_correction(coarse, MACH))


@pytest.fixture(scope="session")
def coarse_trim(coarse_condition):
    return flexjax.trim(coarse_condition)


def small_aircraft(n_modes: int = 6, payload_kg: float = 0.0) -> "flexjax.Model":
    """A user's own aircraft, built from beams and masses as a user would,
    with nothing named as in the embedded transport: a fuselage beam (grids
    10-14), a straight wing (grids 100-102 right, 200-202 left), a tailplane
    (grids 300, 301) and a fin (grid 400); flaperons `flap_r`/`flap_l`, a
    `stabilator` and a `fin_flap`; one engine grid 13 on the fuselage;
    stations at the wing roots, the outboard wing and the tail roots.
    `payload_kg` [kg] more at the forward fuselage grids 11 and 12 (a
    second mass case)."""
    ids = [10, 11, 12, 13, 14, 100, 101, 102, 200, 201, 202, 300, 301, 400]
    xyz = {10: (6.0, 0, 0), 11: (3.0, 0, 0), 12: (0.0, 0, 0), 13: (-3.0, 0, 0), 14: (-7.0, 0, 0),
           100: (-0.3, 2.0, 0), 101: (-0.6, 5.0, 0), 102: (-0.9, 8.0, 0),
           200: (-0.3, -2.0, 0), 201: (-0.6, -5.0, 0), 202: (-0.9, -8.0, 0),
           300: (-7.5, 2.5, 0), 301: (-7.5, -2.5, 0), 400: (-7.8, 0, -2.5)}
    position = np.array([xyz[i] for i in ids])
    row = {g: k for k, g in enumerate(ids)}
    mass = np.array([900, 1400, 1800, 1300, 500, 420, 300, 160, 420, 300, 160, 90, 90, 70.0])
    mass[[1, 2]] += 0.5 * payload_kg
    offset = np.zeros((len(ids), 3))
    offset[[row[g] for g in (100, 101, 102, 200, 201, 202)], 0] = -0.15  # wing masses aft of the beam
    inertia = np.einsum("n,ij->nij", mass * 0.3, np.eye(3))
    structure = flexjax.Structure(jnp.asarray(ids), jnp.asarray(position), jnp.asarray(mass), jnp.asarray(offset),
                                  jnp.asarray(inertia))
    beams = [(10, 11), (11, 12), (12, 13), (13, 14), (12, 100), (100, 101), (101, 102), (12, 200), (200, 201),
             (201, 202), (14, 300), (14, 301), (14, 400)]
    conn = np.array([[row[a], row[b]] for a, b in beams])
    n = len(beams)
    EA, EI, GJ = np.full(n, 5e8), np.full(n, 4e7), np.full(n, 3e7)
    EI[4:10] = [3e7, 1.5e7, 6e6, 3e7, 1.5e7, 6e6]
    refs = np.tile([0.0, 0.0, 1.0], (n, 1))
    refs[-1] = [0.0, 1.0, 0.0]
    mats = flexjax.beam_stiffness(jnp.asarray(position[conn[:, 0]]), jnp.asarray(position[conn[:, 1]]),
                                  jnp.asarray(refs), jnp.asarray(EA), jnp.asarray(EI), jnp.asarray(2 * EI),
                                  jnp.asarray(GJ))
    groups = ("fuselage",) * 4 + ("wing",) * 6 + ("tail",) * 3
    names = ("fuselage", "wing", "tail")
    stiffness = flexjax.ElementStiffness(jnp.asarray(conn), mats, jnp.ones(n),
                                         jnp.asarray([names.index(g) for g in groups]), names)
    structure = flexjax.center_at_cg(structure)
    shift = np.asarray(structure.position[0]) - position[0]
    modes = flexjax.free_free_modes(structure, stiffness.matrix(len(ids)), n_modes)
    aero = flexjax.aero
    specs = [
        aero.SurfaceSpec("main_r", (0.5, 0.6, 0.0), 1.6, (-0.3, 8.5, 0.0), 1.0, 6, 3,
                         (aero.ControlSurfaceSpec("flap_r", 0.5, 1.0, 0.7),)),
        aero.SurfaceSpec("main_l", (0.5, -0.6, 0.0), 1.6, (-0.3, -8.5, 0.0), 1.0, 6, 3,
                         (aero.ControlSurfaceSpec("flap_l", 0.5, 1.0, 0.7),)),
        aero.SurfaceSpec("tailplane", (-6.8, -2.8, 0.0), 1.0, (-6.8, 2.8, 0.0), 1.0, 4, 2,
                         (aero.ControlSurfaceSpec("stabilator", 0.0, 1.0, 0.0),)),
        aero.SurfaceSpec("fin", (-7.0, 0.0, 0.0), 1.2, (-7.6, 0.0, -2.8), 0.8, 3, 2,
                         (aero.ControlSurfaceSpec("fin_flap", 0.0, 1.0, 0.7),), vertical=True),
    ]
    panels = aero.build_panels(specs).translated(shift)
    pos = np.asarray(structure.position)
    rows = lambda gs: np.array([row[g] for g in gs])
    candidates = [rows([12, 100, 101, 102]), rows([12, 200, 201, 202]), rows([14, 300, 301]), rows([14, 400])]
    metric = [np.array([0.0, 1, 1])] * 3 + [np.array([0.0, 0, 1])]
    group = np.asarray(panels.surface)
    spline = lambda points: aero.rigid_spline(points, structure.position, candidates, group, metric)
    area = float(np.sum(np.asarray(panels.area)[group <= 1]))
    aero_model = aero.AeroModel(panels, spline(panels.load_point), spline(panels.control_point), area_m2=area,
                                chord_m=1.3, span_m=17.0)
    cuts = [("root_r", 4), ("outer_r", 6), ("root_l", 7), ("outer_l", 9), ("tail_root_r", 10), ("fin_root", 12)]
    stations = flexjax.loads.stations_from_cuts(len(ids), conn, pos, cuts, root=row[12])
    setup = flexjax.ControlSetup(pitch={"stabilator": 1.0}, roll={"flap_r": -1.0, "flap_l": 1.0},
                                 yaw={"fin_flap": 1.0}, engine_grids=[13])
    return flexjax.Model(structure, modes, stiffness, "small_aircraft", aero=aero_model, stations=stations,
                         control_setup=setup)


@pytest.fixture(scope="session")
def own_aircraft():
    return small_aircraft()


def make_random_model(seed: int, n_grids: int = 7, n_modes: int = 4, *, stiffness=True):
    """A random lumped-mass model: random offsets, full local inertias, origin
    off the c.g.; modes from modal analysis of a random SPD-on-complement
    stiffness (free-free), or arbitrary random shapes when `stiffness=False`."""
    rng = np.random.default_rng(seed)
    position = rng.normal(scale=5.0, size=(n_grids, 3)) + np.array([1.0, -0.5, 0.3])
    mass = rng.uniform(50.0, 500.0, n_grids)
    offset = rng.normal(scale=0.5, size=(n_grids, 3))
    a = rng.normal(size=(n_grids, 3, 3))
    inertia = np.einsum("nij,nkj->nik", a, a) * 20.0 + 5.0 * np.eye(3)[None]
    structure = flexjax.Structure(
        jnp.arange(100, 100 + n_grids), jnp.asarray(position), jnp.asarray(mass),
        jnp.asarray(offset), jnp.asarray(inertia),
    )
    if not stiffness:
        shapes = rng.normal(scale=0.01, size=(n_grids, 6, n_modes))
        modes = flexjax.Modes(
            jnp.asarray(shapes), jnp.asarray(np.sort(rng.uniform(1, 10, n_modes))),
            jnp.full(n_modes, 0.02),
        )
        return flexjax.Model(structure, modes, None, name=f"random{seed}")
    # Chain of random beams between consecutive grids: a connected free structure.
    conn = np.stack([np.arange(n_grids - 1), np.arange(1, n_grids)], axis=1)
    props = [jnp.asarray(rng.uniform(1e6, 1e7, n_grids - 1)) for _ in range(4)]
    mats = flexjax.beam_stiffness(
        jnp.asarray(position[conn[:, 0]]), jnp.asarray(position[conn[:, 1]]),
        jnp.asarray(rng.normal(size=(n_grids - 1, 3))), *props,
    )
    k = flexjax.ElementStiffness(
        jnp.asarray(conn), mats, jnp.ones(n_grids - 1), jnp.zeros(n_grids - 1, dtype=int),
        ("chain",),
    )
    modes = flexjax.free_free_modes(structure, k.matrix(n_grids), n_modes)
    return flexjax.Model(structure, modes, k, name=f"random{seed}")


def assert_close(actual, desired, rtol):
    """`|actual - desired| <= rtol |desired|` in the 2-norm (component-wise
    relative errors of near-zero entries are round-off, not physics)."""
    actual, desired = np.asarray(actual), np.asarray(desired)
    err = np.linalg.norm(actual - desired) / np.linalg.norm(desired)
    assert err <= rtol, f"relative error {err:.3e} > {rtol:.1e}"


def transport_campaign(*, n_modes: int, aero_mesh: str, quasi_steady: bool = False, flight_control=None, **matrix):
    """The generic transport's campaign cases of `flexjax.campaign.case_matrix(**matrix)`, quietly:
    `(cases, parameters, models)`."""
    aircraft = flexjax.models.transport_aircraft(n_modes=n_modes, aero_mesh=aero_mesh)
    quiet = lambda *a: None
    matrix = flexjax.campaign.case_matrix(aircraft, say=quiet, **matrix)
    return flexjax.campaign.campaign_cases(aircraft, matrix, quasi_steady=quasi_steady, flight_control=flight_control,
                                           say=quiet)
