"""`flexjax report`: a short loads report that a loads engineer could hand
on, in Markdown with its figures: the campaign's envelope along the
stations, correlated-load plots, the critical cases by label, and where
given the flutter sweep's V-g diagram and crossings and the continuous
turbulence's A-bar."""

import pathlib
import types

import h5py
import numpy as np

from flexjax import SweepFile
from flexjax.campaign import KINDS, critical_instants

from .._files import atomic_path, decoded
from ._gust_sweep import envelope_figures
from ._plots import flutter_diagram, spanwise_a_bar


def write_report(out_dir, *, sweep, flutter=None, turbulence=None, stations=None, say=print) -> pathlib.Path:
    """Write `out_dir/report.md` and its figures from a campaign's `sweep`
    file, and optionally a `flutter.h5` and a `turbulence.h5` of `flexjax
    flutter` and `flexjax turbulence`; `stations`: the stations to draw
    along and tabulate (default all). Returns the report's path."""
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    data = SweepFile.read(sweep)
    names = list(stations) if stations is not None else list(data.station_names)
    env = data.write_envelope()
    figures = [pathlib.Path(p) for p in envelope_figures(data, env, out, stations=names)]
    done, total = int(data.valid.sum()), len(data.valid)
    lines = [data.record_line("<!--").rstrip("\n"), f"# Loads report: {pathlib.Path(sweep).name}", ""]
    if done < total:
        lines += [f"**PARTIAL**: {done} of {total} cases finished; the envelope and the critical cases below are "
                  "of the finished cases only.", ""]
    kinds = data.parameters.get("kind")
    counts = "" if kinds is None else ", ".join(
        f"{name}: {int(np.sum(np.asarray(kinds) == k))}" for k, name in enumerate(KINDS) if np.any(np.asarray(kinds) == k))
    lines += [f"{total} cases ({counts or 'see the sweep file'}), {len(data.station_names)} stations, coupling "
              f"`{data.coupling}`, loads by `{data.loads_method}` force summation.", "",
              "## Envelope", "", f"![envelope along the stations]({figures[0].name})", "",
              f"Correlated loads at {names[0]}:", "", f"![Fz-My]({figures[1].name}) ![Mx-My]({figures[2].name})", "",
              "## Critical cases", "",
              "| station | component | | value | case | t [s] | n_z |", "| --- | --- | --- | ---: | --- | ---: | ---: |"]
    for r in critical_instants(data, names, env):
        if r["component"] in ("Fz", "Mx", "My"):
            label = "kN" if r["component"].startswith("F") else "kN m"
            nz = "" if r["load_factor"] is None else f"{r['load_factor']:.2f}"
            lines.append(f"| {r['station']} | {r['component']} | {r['kind']} | {r['value'] / 1e3:.1f} {label} | "
                         f"`{r['label']}` | {r['time']:.3f} | {nz} |")
    lines.append("")
    if flutter is not None:
        lines += _flutter(flutter, out, figures)
    if turbulence is not None:
        lines += _turbulence(turbulence, out, figures, names)
    report = out / "report.md"
    with atomic_path(report) as partial:
        partial.write_text("\n".join(lines) + "\n")
    say(f"report -> {report} ({len(figures)} figures)")
    return report


def _flutter(path, out: pathlib.Path, figures: list) -> list[str]:
    with h5py.File(path, "r") as f:
        g = f["flutter"]
        zeta, freq, speed = g["damping_ratio"][()], g["frequency_hz"][()], g["airspeed"][()]
        kinds = decoded(g["crossing_kind"][()])
        at_start = g["crossing_at_start"][()] if "crossing_at_start" in g else np.zeros(len(kinds), bool)
        crossings = [{"mode": int(m), "speed_m_s": float(v), "frequency_hz": float(h), "kind": k, "at_start": bool(a)}
                     for m, v, h, k, a in zip(g["crossing_mode"][()], g["crossing_speed"][()],
                                              g["crossing_frequency_hz"][()], kinds, at_start)]
        where = f"Mach {g.attrs['mach']:g}, {g.attrs['altitude_m']:.0f} m"
    sweep = types.SimpleNamespace(airspeed=speed, g=-2 * zeta, frequency_hz=freq, eigenvalue=zeta, crossings=crossings)
    figure = flutter_diagram(sweep, out / "report_flutter.png")
    figures.append(figure)
    lines = ["## Flutter", "", f"Non-matched sweep at {where}, {speed[0]:.1f}-{speed[-1]:.1f} m/s.", "",
             f"![V-g and V-f]({figure.name})", ""]
    if not crossings:
        return lines + [f"No flutter or divergence up to {speed[-1]:.1f} m/s.", ""]
    lines += ["| kind | mode | speed [m/s] | frequency [Hz] |", "| --- | ---: | ---: | ---: |"]
    for c in crossings:
        speed_text = f"below {c['speed_m_s']:.1f} (unstable at the first speed)" if c["at_start"] \
            else f"{c['speed_m_s']:.1f}"
        lines.append(f"| {c['kind']} | {c['mode']} | {speed_text} | {c['frequency_hz']:.2f} |")
    return lines + [""]


def _turbulence(path, out: pathlib.Path, figures: list, stations: list[str]) -> list[str]:
    with h5py.File(path, "r") as f:
        g = f["vertical"]
        result = types.SimpleNamespace(names=list(decoded(g["names"][()])), a_bar=g["a_bar"][()])
        n0, change = g["n0_hz"][()], g["n0_change"][()] if "n0_change" in g else None
        intensity, where = float(f.attrs["intensity_m_s"]), f"Mach {f.attrs['mach']:g}, {f.attrs['altitude_m']:.0f} m"
        cutoff = g.attrs.get("n0_cutoff_rad_s", np.nan)
    along = [s for s in stations if f"{s}.Mx" in result.names]
    lines = ["## Continuous turbulence (vertical)", "",
             f"CS 25.341(b) at {where}, U_sigma {intensity:.2f} m/s TAS; N0 counted up to {cutoff:.0f} rad/s.", ""]
    if along:
        figure = spanwise_a_bar(result, along, np.arange(len(along)), out / "report_a_bar.png")
        figures.append(figure)
        lines += [f"![A-bar along the stations (in order)]({figure.name})", ""]
    lines += ["| output | A-bar [per m/s] | N0 [Hz] |", "| --- | ---: | ---: |"]
    for s in along:
        i = result.names.index(f"{s}.Mx")
        converged = change is None or abs(change[i]) <= 0.01
        lines.append(f"| {s}.Mx | {result.a_bar[i]:.4g} | {n0[i]:.2f}{'' if converged else ' (not converged)'} |")
    return lines + [""]
