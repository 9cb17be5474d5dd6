"""`flexjax demo`: the example of [R] section V in one call, a 25.349 roll
maneuver from a 1.67 g pull-up, coupled versus uncoupled, with consistent
force-summation loads, on the generic transport."""

import pathlib
import time

import numpy as np

from flexjax import FlightCondition, Model, run_case, save_model, trim
from flexjax.cases import roll_maneuver
from flexjax.loads import COMPONENTS
from flexjax.models import RIGHT_OUTER_ENGINE_GRID, RIGHT_WING_STATIONS, generic_transport, transport_aero_correction

from .._files import MODEL_GROUPS, atomic_path, check_overwrite
from ._plots import subplots


def run_demo(out_dir, *, aero_mesh: str = "default", n_modes: int = 30, altitude_m: float = 3000.0,
             mach: float = 0.55, load_factor: float = 1.67, aileron_deg: float = 15.0,
             say=print) -> dict:
    """Trim at `load_factor`, fly the roll maneuver with coupling "full"
    (loads: coupled FSM) and "none" (loads: conventional FSM), write
    `results.h5` (the model and both cases) and PNG figures to `out_dir`,
    print a table of the largest differences; returns a summary dict."""
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    model = generic_transport(n_modes=n_modes, aero_mesh=aero_mesh)
    condition = FlightCondition(model, mach, altitude_m, load_factor=load_factor,
                                extra_loads=transport_aero_correction(model, mach, altitude_m))
    say(f"model: {model.n_grids} grids, {model.n_modes} modes, {model.aero.panels.n_panels} panels; "
        f"flight: Mach {mach}, {float(condition.airspeed):.1f} m/s, {altitude_m:.0f} m, n_z {load_factor}")
    path = out / "results.h5"
    # The file appears whole when both cases are in it; a rerun replaces only a demo's own results.
    check_overwrite(path, MODEL_GROUPS | {"cases"}, overwrite=False, writer="flexjax demo")
    with atomic_path(path) as partial:
        save_model(model, partial, overwrite=True)  # the fresh temporary file is our own
        runs, trims = _fly(condition, aileron_deg, partial, say)
    table = _difference_table(model, runs)
    say("\nlargest coupled-vs-uncoupled differences of peak station loads (|peak| > 5 % of the component's maximum):")
    say(f"  {'station':22s} {'comp':4s} {'coupled':>12s} {'uncoupled':>12s} {'diff':>8s}")
    for row in table[:12]:
        say(f"  {row['station']:22s} {row['component']:4s} {row['coupled']:12.4g} {row['uncoupled']:12.4g} "
            f"{100 * row['relative']:+7.2f}%")
    figures = _figures(model, runs, out)
    markdown = readme_table(model, runs, trims, condition)
    (out / "table.md").write_text(markdown)
    say(f"\nwritten {path}, table.md and {len(figures)} figures to {out} ({time.perf_counter() - t_start:.0f} s)")
    return {"results": str(path), "figures": [str(f) for f in figures], "table": table, "markdown": markdown,
            "residuals": {c: {"elastic": float(run.residual_elastic.max()), "rigid": float(run.residual_rigid.max())}
                          for c, run in runs.items()}}


def _fly(condition, aileron_deg: float, path, say) -> tuple[dict, dict]:
    """Trim and fly the roll coupled ("full") and conventional ("none"),
    saving each case to `path`; returns the runs and trims by coupling."""
    runs, trims = {}, {}
    for coupling in ("full", "none"):
        t0 = time.perf_counter()
        tr = trims[coupling] = trim(condition, coupling=coupling)
        run = run_case(roll_maneuver(tr, aileron_deg=aileron_deg, label=f"roll_{coupling}"), coupling=coupling,
                       n_out=301)
        run.save(path)
        runs[coupling] = run
        r = run.result
        say(f"{coupling:>4s}: trim alpha {np.degrees(float(tr.alpha)):.2f} deg, stabiliser "
            f"{np.degrees(float(tr.stabiliser)):.2f} deg, elevator {np.degrees(float(tr.pitch)):.2f} deg, thrust {float(tr.thrust_N) / 1e3:.0f} kN; max roll rate "
            f"{np.degrees(float(r.Omega[:, 0].max())):.1f} deg/s; {run.loads_method} identities: elastic "
            f"{float(run.residual_elastic.max()):.1e}, rigid {float(run.residual_rigid.max()):.1e} "
            f"({time.perf_counter() - t0:.1f} s)")
    return runs, trims


README_START = "<!-- flexjax demo: table start -->"
README_END = "<!-- flexjax demo: table end -->"


def readme_table(model: Model, runs: dict, trims: dict, condition) -> str:
    """The README's table of the paper's example, from the demo's own
    results: trim, roll rate, sideslip, inertia products and the coupled vs
    uncoupled peaks of the lateral loads at engines, pylons and fuselage and
    of the vertical wing shear (markdown)."""
    deg = np.degrees
    st = model.stations
    full, none = runs["full"], runs["none"]
    peak = lambda run, rows, comp: np.abs(np.asarray(run.station_loads)[:, rows, comp]).max(axis=0)

    def row(label, a, b, unit, scale=1.0, digits=1):
        a, b = a / scale, b / scale
        diff = f"{100 * (a - b) / b:+.1f} %" if b != 0 else "-"
        return f"| {label} | {a:.{digits}f} | {b:.{digits}f} | {unit} | {diff} |"

    lines = [f"Generic transport, {model.aero.panels.n_panels} panels, {model.n_modes} modes; Mach "
             f"{float(condition.mach):g}, {float(condition.altitude_m):.0f} m, n_z {float(condition.load_factor):g}; "
             "quasi-steady VLM with the example database.", "",
             "| quantity | coupled (full) | uncoupled (none) | unit | difference |", "|---|---|---|---|---|"]
    for label, get in (("trim angle of attack", lambda t: deg(float(t.alpha))),
                       ("trim stabiliser", lambda t: deg(float(t.stabiliser))),
                       ("trim elevator", lambda t: deg(float(t.pitch)))):
        lines.append(f"| {label} | {get(trims['full']):.2f} | {get(trims['none']):.2f} | deg | |")
    p = {c: np.asarray(r.result.Omega[:, 0]) for c, r in runs.items()}
    t = np.asarray(full.result.t)
    lines.append(row("peak roll rate", deg(p["full"].max()), deg(p["none"].max()), "deg/s"))
    lines.append(f"| time of peak roll rate | {t[p['full'].argmax()]:.2f} | {t[p['none'].argmax()]:.2f} | s | |")
    # The seed's "high roll rate condition" is the end of the aileron hold, 3.5 s: the roll rate there.
    at = {c: np.interp(3.5, t, v) for c, v in p.items()}
    lines.append(row("roll rate at 3.5 s (end of the hold)", deg(at["full"]), deg(at["none"]), "deg/s"))
    beta = {c: np.abs(np.arcsin(np.asarray(r.result.V[:, 1]) / np.linalg.norm(np.asarray(r.result.V), axis=1))).max()
            for c, r in runs.items()}
    lines.append(row("peak sideslip", deg(beta["full"]), deg(beta["none"]), "deg", digits=2))
    for label, (i, j) in (("J_xy", (0, 1)), ("J_yz", (1, 2))):
        a, b = (np.abs(np.asarray(r.result.J[:, i, j])).max() for r in (full, none))
        b = 0.0 if b < 1e-9 * a else b  # J0 of the symmetric aircraft: zero to round-off
        lines.append(f"| peak abs {label} | {a:.4g} | {b:.4g} | kg m^2 | (uncoupled: J0) |")
    engines = model.structure.index_of(list(model.control_setup.engine_grids))
    for grid, k in zip(model.control_setup.engine_grids, np.asarray(engines)):
        a, b = (np.abs(np.asarray(r.nodal_loads)[:, k, 1]).max() for r in (full, none))
        lines.append(row(f"engine grid {grid} nodal Fy", a, b, "kN", 1e3))
    for name in [n for n in st.names if n.startswith("pylon_")]:
        k = st.index(name)
        lines.append(row(f"{name} Fy", peak(full, [k], 1)[0], peak(none, [k], 1)[0], "kN", 1e3))
    fus = [st.index(n) for n in st.names if n.startswith("fuselage_")]
    aft = fus[len(fus) // 2:]
    a, b = peak(full, aft, 1), peak(none, aft, 1)
    k = int(np.argmax(np.abs(a - b) / b))
    lines.append(row(f"aft fuselage Fy (largest change, {st.names[aft[k]]})", a[k], b[k], "kN", 1e3))
    wing = [st.index(n) for n in st.names if n.startswith("wing_")]
    a, b = peak(full, wing, 2), peak(none, wing, 2)
    k = int(np.argmax(np.abs(a - b) / b))
    lines.append(row(f"vertical wing shear Fz (largest change, {st.names[wing[k]]})", a[k], b[k], "kN", 1e3))
    return "\n".join(lines) + "\n"


def update_readme(path, markdown: str) -> None:
    """Replace the text between the README's demo-table markers by `markdown`."""
    path = pathlib.Path(path)
    text = path.read_text()
    if README_START not in text or README_END not in text:
        raise ValueError(f"{path}: no '{README_START}' ... '{README_END}' markers to put the table between")
    head, rest = text.split(README_START, 1)
    _, tail = rest.split(README_END, 1)
    path.write_text(f"{head}{README_START}\n{markdown}{README_END}{tail}")


def _difference_table(model: Model, runs: dict) -> list[dict]:
    comps = COMPONENTS
    peak = {c: np.abs(np.asarray(run.station_loads)).max(axis=0) for c, run in runs.items()}  # (S, 6)
    scale = np.maximum(peak["full"], peak["none"]).max(axis=0)  # per component
    rows = []
    for s, name in enumerate(model.stations.names):
        for k, comp in enumerate(comps):
            a, b = peak["full"][s, k], peak["none"][s, k]
            if max(a, b) > 0.05 * scale[k]:
                rows.append(dict(station=name, component=comp, coupled=float(a), uncoupled=float(b),
                                 relative=float((a - b) / b)))
    return sorted(rows, key=lambda r: -abs(r["relative"]))


def _figures(model: Model, runs: dict, out: pathlib.Path) -> list:
    style = {"full": dict(color="C0", label="coupled (full)"), "none": dict(color="C3", ls="--", label="uncoupled (mean axes)")}
    files = []

    def save(fig, name):
        fig.tight_layout()
        fig.savefig(out / name, dpi=110)
        files.append(out / name)

    # The first roll surface with a positive gain (a left aileron: trailing
    # edge down for a roll to starboard).
    roll_surface = next(n for n, gain in model.control_setup.roll if gain > 0)
    fig, ax = subplots(3, 1, figsize=(7, 8), sharex=True)
    for c, run in runs.items():
        r = run.result
        ax[0].plot(r.t, np.degrees(r.Omega[:, 0]), **style[c])
        ax[1].plot(r.t, np.degrees(r.Omega_dot[:, 0]), **style[c])
        ax[2].plot(r.t, np.degrees(run.controls[:, run.control_names.index(roll_surface)]), **style[c])
    ax[0].set_ylabel("roll rate p [deg/s]")
    ax[1].set_ylabel("roll acceleration [deg/s^2]")
    ax[2].set_ylabel(f"{roll_surface} [deg]\n(trailing edge down)")
    ax[2].set_xlabel("time [s]")
    ax[0].legend()
    ax[0].set_title("CS 25.349 roll maneuver from a 1.67 g pull-up")
    save(fig, "roll_rate_acceleration_aileron.png")

    fig, ax = subplots(2, 1, figsize=(7, 5.5), sharex=True)
    for c, run in runs.items():
        r = run.result
        ax[0].plot(r.t, r.J[:, 0, 1], **style[c])
        ax[1].plot(r.t, r.J[:, 1, 2], **style[c])
    ax[0].set_ylabel("J_xy [kg m^2]")
    ax[1].set_ylabel("J_yz [kg m^2]")
    ax[1].set_xlabel("time [s]")
    ax[0].legend()
    ax[0].set_title("inertia tensor of the deformed aircraft (uncoupled: J0)")
    save(fig, "inertia_products.png")

    engine = int(model.structure.index_of(RIGHT_OUTER_ENGINE_GRID)[0])
    fig, ax = subplots(figsize=(7, 4))
    for c, run in runs.items():
        ax.plot(run.t, np.asarray(run.nodal_loads)[:, engine, 1] / 1e3, **style[c])
    ax.set_xlabel("time [s]")
    ax.set_ylabel("lateral nodal force Fy [kN]")
    ax.set_title(f"outer pylon node (right outer engine, grid {RIGHT_OUTER_ENGINE_GRID})")
    ax.legend()
    save(fig, "outer_pylon_lateral_force.png")

    st = model.stations
    wing = [st.index(n) for n in RIGHT_WING_STATIONS]
    y = np.asarray(st.point)[wing, 1]
    fig, ax = subplots(1, 2, figsize=(11, 4.2))
    for k, comp in ((0, 1), (1, 2)):
        for c, run in runs.items():
            s = np.asarray(run.station_loads)[:, wing, comp] / 1e3
            ax[k].plot(y, s.max(0), marker="o", ms=3, **style[c])
            ax[k].plot(y, s.min(0), marker="v", ms=3, **{**style[c], "label": None})
        ax[k].set_xlabel("station y [m] (right wing)")
        ax[k].set_ylabel(f"{COMPONENTS[comp]} envelope [kN] (max, min)")
        ax[k].grid(alpha=0.3)
    ax[0].set_title("wing shear Fy")
    ax[1].set_title("wing shear Fz")
    ax[0].legend()
    save(fig, "wing_shear_envelopes.png")

    peak = {c: np.abs(np.asarray(run.nodal_loads)[:, :, :3]).max(axis=0) for c, run in runs.items()}
    rel = (peak["full"] - peak["none"]) / np.maximum(peak["none"], 1e-3 * peak["none"].max(axis=0))
    ids = np.asarray(model.structure.grid_id)
    fig, ax = subplots(figsize=(12, 4))
    x = np.arange(len(ids))
    for k, comp in enumerate(("Fx", "Fy", "Fz")):
        ax.bar(x + (k - 1) * 0.28, 100 * rel[:, k], width=0.28, label=comp)
    ax.set_xticks(x[::2], ids[::2], rotation=90, fontsize=7)
    ax.set_ylabel("max nodal force: coupled vs uncoupled [%]")
    ax.set_xlabel("grid id (1xxx fuselage, 2xxx/3xxx wings, 4xxx engines, 5-7xxx tails)")
    ax.legend()
    save(fig, "nodal_force_differences.png")
    return files
