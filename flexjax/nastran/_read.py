"""`read_nastran`: a Nastran deck and its matrices as a flexjax `Model`."""

import os
import warnings
from collections.abc import Sequence

import jax.numpy as jnp
import numpy as np
import scipy.sparse
import scipy.sparse.linalg

from .._devices import available_memory_bytes
from .._errors import ModelError
from .._model._controls import ControlSetup
from .._model._model import Model, center_at_cg
from .._model._modes import Modes, free_free_modes
from .._model._sparse_modes import GUARD
from .._model._structure import SparseStiffness, Structure, rigid_modes_at
from .._model._validate import validate_model
from ._aero import aero_model
from ._deck import BASIC_TO_BODY, MASS_CARDS, grid_table, read_deck
from ._matrices import check_square, read_matrices, stored_entries
from ._monitor import kept_grids, stations as monitor_stations
from ._reduce import (
    NotLumped,
    block_rotation,
    card_mass_matrix,
    dependent_grids,
    lumped_elements,
    lumping,
    reduction,
    to_body,
)


def _lumped(M, grid_ids, position, warn: bool) -> Structure:
    """The structure of grid mass matrix `M` (body axes) on `grid_ids` at
    `position`: a mass element per grid where `M` is block-diagonal, else
    the whole matrix as `coupled_mass` (with a warning if `warn`)."""
    try:
        m, s, J = lumped_elements(M, grid_ids)
        coupled = None
    except NotLumped as why:
        # A mass that couples grids or directions: the general grid-mass route.
        N = len(grid_ids)
        if 6 * N > COUPLED_MASS_MAX_DOF:
            raise ModelError(f"read_nastran: {why}; flexjax keeps such a mass as a dense grid mass matrix, which "
                             f"for {N} grids would take {(6 * N) ** 2 * 8 / 1e9:.1f} GB: lump the mass (CONM2 per "
                             "grid) or reduce the deck") from None
        if warn:
            warnings.warn(f"read_nastran: {why}; the model keeps the whole grid mass matrix "
                          "(Structure.coupled_mass, theory §4b)", stacklevel=3)
        coupled = jnp.asarray((0.5 * (M + M.T)).toarray())
        m, s, J = np.zeros(N), np.zeros((N, 3)), np.zeros((N, 3, 3))
    return Structure(jnp.asarray(grid_ids), jnp.asarray(position), jnp.asarray(m), jnp.asarray(s), jnp.asarray(J),
                     coupled)


def _with_kept_grids(T, K, M, ids, pos_basic, model_rows, indep_rows, shift, modes):
    """`(structure, K, modes)` on the model grids `model_rows` (the
    independent grids and the dependent ones kept apart, `_monitor`): each
    kept grid with its own mass, `K_m = T_m' K T_m`, and the independent
    grids' modes moved rigidly onto them, `Phi_m = E Phi_n` (`T_m E = T`, so
    the generalised mass and stiffness are unchanged)."""
    T_m, E = lumping(T, model_rows, indep_rows)
    structure = _lumped(to_body(T_m.T @ M @ T_m), ids[model_rows], pos_basic[model_rows] @ BASIC_TO_BODY, warn=False)
    K_m = to_body(T_m.T @ K @ T_m)
    flip_m, flip_n = (np.tile(np.diag(BASIC_TO_BODY), 2 * len(r)) for r in (model_rows, indep_rows))
    phi = (scipy.sparse.diags_array(flip_m) @ E @ scipy.sparse.diags_array(flip_n)
           @ np.asarray(modes.shapes).reshape(-1, modes.n_modes))
    return (structure.translated(jnp.asarray(shift)), scipy.sparse.csc_array(0.5 * (K_m + K_m.T)),
            Modes(jnp.asarray(phi.reshape(len(model_rows), 6, -1)), modes.frequency_hz, modes.damping_ratio))


def _check_rigid_mass(M: scipy.sparse.sparray, n: int) -> None:
    """A rigid translation must see the same mass in x, y and z."""
    T = np.kron(np.ones((n, 1)), np.vstack([np.eye(3), np.zeros((3, 3))]))
    m_tt = T.T @ (M @ T)
    m = np.trace(m_tt) / 3
    if m <= 0 or np.abs(m_tt - m * np.eye(3)).max() > 1e-9 * m:
        raise ModelError(f"the mass of a rigid translation is {np.diag(m_tt)} kg in x, y, z: a directional mass "
                         "(CMASS on single components of a grid) is not a mass of the aircraft; give such masses "
                         "on all three translations or as CONM2")


def read_nastran(
    bdf: str | os.PathLike | Sequence[str | os.PathLike],
    *,
    matrices: str | os.PathLike | Sequence[str | os.PathLike] | None = None,
    n_modes: int = 20,
    mass: str | None = None,
    damping_ratio: float = 0.02,
    downwash=None,
    control_setup: ControlSetup | dict | None = None,
    name: str | None = None,
    reference_chord_m: float | None = None,
    station_grids: str = "set",
) -> Model:
    """Read a Nastran model: bulk data plus the stiffness (and mass) matrices
    of a SOL 103 run, as a `flexjax.Model` in body axes centred at its c.g.

    **Arguments:**

    - `bdf`: the bulk-data file, or a list of files read as one deck (one per
      component or card type, no executive or case control needed).
      `INCLUDE` is followed. Cards read: `GRID` (CP, CD), `CORD2R`/`CORD1R`,
      `CONM2`, `CONM1`, `CMASS2`, `RBE2`, `RBE3`, `CAERO1`, `AEFACT`,
      `AESURF`, `AELIST`, `SPLINE1/2/4/5`, `SET1`, `AECOMP`, `MONPNT1`,
      `AEROS`, `DMI`.
    - `matrices`: one file or a list: MSC Nastran HDF5 matrix output (`.h5`),
      OP4 (`.op4`) or DMIG punch cards (anything else). `KGG` is required;
      `MGG` and `GM` are used where present. g-set order (grids by id, 6
      DOFs each), in the grids' CD systems, as Nastran writes them.
    - `n_modes`: elastic modes to keep.
    - `mass`: `"matrix"` (`MGG`) or `"cards"` (CONM2, CONM1, CMASS2);
      default `"matrix"` when the files hold `MGG`.
    - `damping_ratio`: modal damping ratio.
    - `downwash`: camber and twist per box [rad], as an array `(P,)` or the
      name of a DMI (column 1); default the deck's `W2GJ` if it has one;
      `False` for none (a flat lattice, the deck's W2GJ left out).
    - `control_setup`: a `flexjax.ControlSetup` (or its keyword dict) naming
      the AESURF labels that pitch, roll and yaw the aircraft; default the
      one `write_nastran` stored in the deck, else none.
    - `name`: the model's name; default the deck's file name (its
      directory's name for a list of files).
    - `reference_chord_m`: the reference chord [m] of a deck without an
      `AEROS` card (required then: the RFA's reduced frequencies and the
      coefficients are relative to it; a deck with AEROS refuses it).
    - `station_grids`: where a MONPNT1's set takes some grids of an RBE2
      cluster and not others: `"set"` (default, as Nastran and the
      established loads tools) counts the set's grids only, the model keeping
      that cluster's grids as grids of their own (moved rigidly by the
      modes); `"cluster"` counts the whole cluster (warned) on a model of the
      independent grids only.

    What is done with each card, the axes and the reduction:
    `docs/nastran.md`. Errors name the card, its id and the field.
    """
    deck, meta = read_deck(bdf)
    ids, pos_basic, cd_axes = grid_table(deck)
    if matrices is None:
        raise ModelError("read_nastran: matrices= is required: flexjax does not assemble elements; give the KGG "
                         "(and MGG, GM) of a Nastran run, e.g. HDF5OUT MTX YES with CRDB_MTX KGG, or DMIG punch")
    _check_memory(len(ids), stored_entries(matrices), n_modes)
    mats = read_matrices(matrices, ids)
    if "KGG" not in mats:
        raise ModelError(f"matrices: no KGG among {sorted(mats)}: the g-set stiffness is required")
    to_basic = block_rotation(cd_axes)
    K = to_basic @ check_square("KGG", mats["KGG"], ids) @ to_basic.T
    _check_plausible(K, pos_basic)
    mass = mass or ("matrix" if "MGG" in mats else "cards")
    if mass == "matrix":
        if "MGG" not in mats:
            raise ModelError(f"mass='matrix': no MGG among the matrices {sorted(mats)}; use mass='cards'")
        M = to_basic @ check_square("MGG", mats["MGG"], ids) @ to_basic.T
    elif mass == "cards":
        unread = [(n, i, w) for n, i, w in deck.flexjax_dropped if n in MASS_CARDS]
        if unread:
            name, ident, where = unread[0]
            raise ModelError(f"{where}: {name} {ident} could not be parsed (warned above), and mass='cards' takes the "
                             "mass from the cards: mend it, or take the mass from MGG (mass='matrix')")
        M = card_mass_matrix(deck, ids, pos_basic, cd_axes)
    else:
        raise ValueError(f"mass = {mass!r}: must be 'matrix' or 'cards'")
    dependents = dependent_grids(deck, ids)
    dep_rows = np.array([i for i, g in enumerate(ids) if int(g) in dependents], dtype=np.int64)
    indep_rows = np.array([i for i, g in enumerate(ids) if int(g) not in dependents], dtype=np.int64)
    GM = mats.get("GM")
    T, indep_rows = reduction(deck, ids, pos_basic, dependents, GM,
                              None if GM is None else (cd_axes[dep_rows], cd_axes[indep_rows]))
    K_n = to_body(T.T @ K @ T)
    M_n = to_body(T.T @ M @ T)
    _check_rigid_mass(M_n, len(indep_rows))
    # The modes are those of the independent grids; the model's grids may add dependent grids kept apart for
    # the stations (`_monitor`), which the modes move rigidly (u_m = E u_n).
    structure = _lumped(M_n, ids[indep_rows], pos_basic[indep_rows] @ BASIC_TO_BODY, warn=True)
    _check_mass(float(structure.total_mass), np.asarray(structure.center_of_gravity), np.asarray(structure.position))
    centered = center_at_cg(structure)
    shift = np.asarray(centered.position[0] - structure.position[0])
    K_n = scipy.sparse.csc_array(0.5 * (K_n + K_n.T))
    # The dense method below DENSE_MODES_MAX_DOF (exact, a fraction of a second), shift-invert Lanczos above.
    modes = free_free_modes(centered, jnp.asarray(K_n.toarray()) if K_n.shape[0] <= DENSE_MODES_MAX_DOF else K_n,
                            n_modes, damping_ratio=damping_ratio)
    kept = kept_grids(deck, dependents, station_grids)
    model_rows = np.array([i for i, g in enumerate(ids) if int(g) not in dependents or int(g) in kept], np.int64)
    stiffness = K_n
    if kept:
        centered, stiffness, modes = _with_kept_grids(T, K, M, ids, pos_basic, model_rows, indep_rows, shift, modes)
    names = meta.get("names", {})
    aero, _ = aero_model(deck, ids, pos_basic, dependents, model_rows, shift, names, downwash, reference_chord_m)
    stations = monitor_stations(deck, ids, dependents, model_rows, shift, names)
    setup = control_setup if control_setup is not None else meta.get("control_setup")
    if isinstance(setup, dict):
        setup = ControlSetup(**setup)
    if name is None:
        if isinstance(bdf, (str, os.PathLike)):
            default = os.path.splitext(os.path.basename(os.fspath(bdf)))[0]
        else:
            default = os.path.basename(os.path.dirname(os.path.abspath(os.fspath(list(bdf)[0]))))
        name = meta.get("name", default)
    model = Model(centered, modes, SparseStiffness.from_scipy(stiffness), name=name, aero=aero, stations=stations,
                  control_setup=setup)
    _check_frequencies(np.asarray(modes.frequency_hz))
    return validate_model(model)


DENSE_MODES_MAX_DOF = 3000
"""Decks up to this many DOFs (500 grids) get their modes by the dense
method; larger ones by shift-invert Lanczos on the sparse KGG (the two
agree to 1e-10, tested). Dense, the eigen-solution grows with the cube."""

COUPLED_MASS_MAX_DOF = 12_000
"""A mass matrix that couples grids is kept dense (`Structure.coupled_mass`,
1.2 GB at this size); a larger one is refused."""


# Measured on the grillage decks (`bench_import_scale`): the import's peak memory above that of the
# process before it is 0.35 GB at 5010 grids (243k stiffness entries) and 0.79 GB at 20020 (971k): the file's
# arrays, the CSC copies in CD, basic and reduced axes, the factor, pyNastran's cards and the structure.
BYTES_PER_ENTRY, BYTES_PER_GRID = 500, 20_000


def import_bytes(n_grids: int, entries: int, n_modes: int) -> int:
    """An estimate of the peak memory [bytes] of reading a deck of `n_grids`
    grids whose matrices hold `entries` values. A mesh whose stiffness
    factor fills in more than a lattice's needs more."""
    lanczos = 8 * 6 * n_grids * (7 * (n_modes + GUARD) + 1)  # ARPACK's 2k + 1 vectors and the Ritz step's
    return int(BYTES_PER_ENTRY * entries + BYTES_PER_GRID * n_grids + lanczos)


def _check_memory(n_grids: int, entries: int, n_modes: int) -> None:
    """Refuse a deck whose import would not fit in the memory available,
    before its matrices are read."""
    need, have = import_bytes(n_grids, entries, n_modes), available_memory_bytes()
    if have is not None and need > have:
        raise ModelError(f"read_nastran: the deck has {n_grids} grids and its matrices about {entries:.3g} values; "
                         f"reading it needs about {need / 1e9:.3g} GB, and this machine has {have / 1e9:.3g} GB "
                         "available: free memory, use a larger machine, or reduce the deck (e.g. Nastran's "
                         "Guyan or modal reduction to the grids flexjax needs)")


# A free structure's stiffness leaves rigid motion free to round-off (1e-15 on good decks); units or grid
# orders that differ between the deck and the matrices leave a residual of order 1e-3..1e-2.
GROUNDING_TOLERANCE = 1e-8


def _check_plausible(K: scipy.sparse.sparray, position: np.ndarray) -> None:
    """Warnings that name the likely unit error: a stiffness that does not
    leave the grids' rigid-body motion free (`||K Phi_R|| / (||K|| ||Phi_R||)`
    above `GROUNDING_TOLERANCE`), and a span outside 0.5-150 m."""
    n = len(position)
    rigid = np.asarray(rigid_modes_at(jnp.asarray(position))).reshape(6 * n, 6)
    scale = float(scipy.sparse.linalg.norm(K)) * float(np.linalg.norm(rigid))
    residual = float(np.linalg.norm(K @ rigid)) / max(scale, 1e-300)
    if residual > GROUNDING_TOLERANCE:
        warnings.warn(f"read_nastran: KGG does not leave the rigid-body motion of the deck's grids free (relative "
                      f"residual {residual:.1e}, a consistent deck gives ~1e-15): the matrices' units or grid order "
                      "may not be the deck's (e.g. grids in mm with matrices in SI), or KGG is constrained",
                      stacklevel=3)
    span = float(np.ptp(position[:, 1])) if n else 0.0
    if n > 1 and not 0.5 <= span <= 150.0:
        warnings.warn(f"read_nastran: the grids span {span:.4g} m across y: flexjax reads SI units (m, kg, N); a deck "
                      f"in {'mm' if span > 150 else 'km or another unit'} needs converting", stacklevel=3)


# Mass over span squared of flying aircraft: about 1 kg/m^2 (gliders, small UAVs), 10 (light aircraft),
# 70 (a 250 t transport of 60 m), 200 (fighters); a factor 1000 (tonnes, grams) leaves the range.
MASS_PER_SPAN2_KG_M2 = (0.3, 1000.0)


def _check_mass(mass_kg: float, cg: np.ndarray, position: np.ndarray) -> None:
    """Warnings that name the likely unit error: a mass over span squared
    outside `MASS_PER_SPAN2_KG_M2` (MGG in tonnes or grams with grids in m),
    and a c.g. outside the box of the grids enlarged by a tenth of its size
    (mass offsets in another unit than the grids, or negative masses)."""
    low, high = position.min(axis=0), position.max(axis=0)
    span = float(high[1] - low[1])
    if span >= 0.5 and not MASS_PER_SPAN2_KG_M2[0] <= mass_kg / span**2 <= MASS_PER_SPAN2_KG_M2[1]:
        unit = "tonnes" if mass_kg / span**2 < MASS_PER_SPAN2_KG_M2[0] else "grams"
        warnings.warn(f"read_nastran: the mass is {mass_kg:.4g} kg for a span of {span:.4g} m ({mass_kg / span**2:.3g} "
                      f"kg/m^2; aircraft have {MASS_PER_SPAN2_KG_M2[0]:g}-{MASS_PER_SPAN2_KG_M2[1]:g}): the mass may be "
                      f"in {unit} (flexjax reads kg; check MGG, CONM2 and WTMASS)", stacklevel=3)
    margin = 0.1 * float(np.max(high - low))
    if np.any(cg < low - margin) or np.any(cg > high + margin):
        warnings.warn(f"read_nastran: the centre of gravity {np.round(cg, 3).tolist()} m lies outside "
                      f"the structure's grids ({np.round(low, 2).tolist()} to {np.round(high, 2).tolist()} m): mass "
                      "offsets may be in another unit than the grids, or masses negative", stacklevel=3)


def _check_frequencies(frequency_hz: np.ndarray) -> None:
    """A warning where the first elastic frequency is outside 0.05-200 Hz
    (a stiffness or mass off by a unit factor: KGG x 1e-6 or MGG / 1000)."""
    if frequency_hz.size and not 0.05 <= float(frequency_hz[0]) <= 200.0:
        warnings.warn(f"read_nastran: the first elastic frequency is {float(frequency_hz[0]):.4g} Hz, outside "
                      "0.05-200 Hz of an aircraft: KGG and MGG may not be in the same (SI) units", stacklevel=3)
