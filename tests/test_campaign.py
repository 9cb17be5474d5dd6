"""The public campaign layer and the aircraft file: the transport's file
holds its constants, every key is checked by name, and an aircraft file
beside a Nastran deck flies the campaign, flutter and turbulence jobs."""

import h5py
import numpy as np
import pytest

import flexjax
from flexjax.cli import main

BASE = """name = "mine"
max_operating_altitude_m = 12000.0
cl_max = 1.4
lift_slope_per_rad = 5.0
[design_speeds]
vc_eas_m_s = 130.0
mc = 0.45
[weights_kg]
mtow = 10000.0
mlw = 9500.0
mzfw = 9000.0
"""


def test_the_transport_s_aircraft_file_holds_its_constants():
    """`flexjax/models/generic_transport.toml` against the constants the
    transport's Python names (so that neither drifts)."""
    models = flexjax.models
    aircraft = models.transport_aircraft()
    assert aircraft.name == "generic_transport"
    speeds, expected = aircraft.design_speeds, models.DESIGN_SPEEDS
    for field in ("vc_eas_m_s", "mc", "vd_eas_m_s", "md"):
        assert getattr(speeds, field) == pytest.approx(getattr(expected, field), rel=1e-12)
    assert aircraft.weights_kg == {k: float(v) for k, v in models.WEIGHTS_KG.items()}
    assert aircraft.max_operating_altitude_m == models.MAX_OPERATING_ALTITUDE_M
    assert aircraft.cl_max == models.TRANSPORT_CL_MAX and aircraft.lift_slope == models.TRANSPORT_LIFT_SLOPE
    assert aircraft.stations == models.RIGHT_WING_STATIONS
    assert aircraft.mass_cases == tuple(models.MASS_CASES)
    for mass, (fuel, payload) in models.MASS_CASES.items():
        assert aircraft.loadings(mass) == (("mid", "forward", "aft") if payload > 0 else ("mid",))
    assert aircraft.aero_correction is models.transport_aero_correction


def test_an_aircraft_file_with_a_model_file(own_aircraft, tmp_path):
    """`model = "FILE.h5"` relative to the aircraft file; read when first
    flown, the same model."""
    flexjax.save_model(own_aircraft, tmp_path / "own.h5")
    (tmp_path / "own.toml").write_text(BASE + '[mass_cases.heavy.mid]\nmodel = "own.h5"\n')
    aircraft = flexjax.campaign.load_aircraft(tmp_path / "own.toml")
    assert aircraft.mass_cases == ("heavy",) and aircraft.altitudes_m == (0.0,)
    model = aircraft.model("heavy", "mid")
    assert aircraft.model("heavy", "mid") is model  # read once
    np.testing.assert_allclose(model.modes.frequency_hz, own_aircraft.modes.frequency_hz, rtol=1e-12)


BAD_FILES = {
    "missing key": (BASE.replace("cl_max = 1.4\n", "") + '[mass_cases.a.mid]\nmodel = "own.h5"\n', "'cl_max' is missing"),
    "typo": (BASE.replace("cl_max", "cl_maxx") + '[mass_cases.a.mid]\nmodel = "own.h5"\n', "unknown key cl_maxx"),
    "not a number": (BASE.replace("1.4", '"high"') + '[mass_cases.a.mid]\nmodel = "own.h5"\n', "cl_max must be a number"),
    "out of range": (BASE.replace("cl_max = 1.4", "cl_max = 14.0") + '[mass_cases.a.mid]\nmodel = "own.h5"\n',
                     "cl_max = 14.0"),
    "two sources": (BASE + '[mass_cases.a.mid]\nmodel = "own.h5"\nbuiltin = "generic_transport"\n', "exactly one of"),
    "no source": (BASE + "[mass_cases.a.mid]\n", "exactly one of"),
    "no model file": (BASE + '[mass_cases.a.mid]\nmodel = "elsewhere.h5"\n', "no model file"),
    "unknown builtin": (BASE + '[mass_cases.a.mid]\nbuiltin = "a380"\n', "flexjax embeds"),
    "builtin option": (BASE + '[mass_cases.a.mid]\nbuiltin = "generic_transport"\nfuel = 1.0\n', "mass_cases.a.mid"),
    "weights order": (BASE.replace("mzfw = 9000.0", "mzfw = 12000.0") + '[mass_cases.a.mid]\nmodel = "own.h5"\n',
                      "MZFW <= MLW <= MTOW"),
    "speeds": (BASE.replace("mc = 0.45", "mc = 1.2") + '[mass_cases.a.mid]\nmodel = "own.h5"\n', "design_speeds"),
    "deck key": (BASE + '[mass_cases.a.mid]\nnastran = {bulk = "own.h5", n_mode = 4}\n', "unknown key .*n_mode"),
    "station rule": (BASE + '[mass_cases.a.mid]\nnastran = {bulk = "own.h5", station_grids = "all"}\n',
                     'station_grids = .all.: must be "set"'),
    "setup": (BASE + '[mass_cases.a.mid]\nnastran = {bulk = "own.h5", control_setup = {roll = ["A"]}}\n',
              "control_setup.pitch is missing"),
    "not TOML": ("name = \n", "not a valid TOML file"),
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_a_bad_aircraft_file_is_refused_naming_the_key(case, tmp_path):
    text, message = BAD_FILES[case]
    (tmp_path / "own.h5").write_bytes(b"")  # a file of that name (never read: the checks come first)
    (tmp_path / "bad.toml").write_text(text)
    with pytest.raises(flexjax.InputError, match=message):
        flexjax.campaign.load_aircraft(tmp_path / "bad.toml")


@pytest.mark.slow
def test_the_example_deck_s_aircraft_file_flies_every_job(tmp_path, capsys):
    """`flexjax example-deck` writes an aircraft file beside the deck, and
    `campaign`, `flutter` and `turbulence` fly it with `--aircraft` (the deck
    imported on the fly, its MONPNT1 stations reported)."""
    deck = tmp_path / "deck"
    assert main(["example-deck", "--out", str(deck), "--coarse"]) == 0
    aircraft = deck / "example.toml"
    assert f"aircraft:  {aircraft}" in capsys.readouterr().out
    camp = tmp_path / "camp"
    assert main(["campaign", "--aircraft", str(aircraft), "--out", str(camp), "--n-modes", "4", "--altitudes", "0",
                 "--speeds", "VC", "--gradients", "30", "--no-maneuvers", "--quasi-steady", "--chunk", "8"]) == 0
    out = capsys.readouterr().out
    assert "4 cases (4 gusts" in out and "mtow-mid-h0-VC-gust" in out
    data = flexjax.SweepFile.read(camp / "sweep.h5")
    assert data.valid.all() and "WR00" in data.station_names
    assert all(name.startswith("mtow-mid-h0-VC-gust-") for name in data.case_names)
    # The critical loads out to stress: one self-equilibrated load set per critical instant.
    assert main(["export-loads", str(camp / "sweep.h5"), "--out", str(tmp_path / "loads.bdf")]) == 0
    assert "flown again: mtow-mid-h0-VC-gust-" in capsys.readouterr().out
    _check_load_sets(tmp_path / "loads.bdf", data)
    for derived in ("loads.bdf", "loads.csv"):  # each records the sweep it is of
        record = flexjax.campaign.made_from(tmp_path / derived, camp / "sweep.h5")
        assert record["done"] == record["cases"] == 4 and not record["partial"]
    assert main(["flutter", "--aircraft", str(aircraft), "--out", str(tmp_path / "flutter"), "--n-modes", "4",
                 "--speeds", "200,260"]) == 0
    with h5py.File(tmp_path / "flutter" / "flutter.h5") as f:
        assert f["flutter/frequency_hz"].shape == (2, 4) and f["flutter"].attrs["mass_case"] == "mtow"
    assert main(["turbulence", "--aircraft", str(aircraft), "--out", str(tmp_path / "turb"), "--n-modes", "4"]) == 0
    assert "WR00.Mx A-bar" in capsys.readouterr().out
    with h5py.File(tmp_path / "turb" / "turbulence.h5") as f:
        assert np.all(f["vertical/a_bar"][()] >= 0)
    # The report of all three, along the aircraft's right-wing stations.
    assert main(["report", "--sweep", str(camp / "sweep.h5"), "--flutter", str(tmp_path / "flutter" / "flutter.h5"),
                 "--turbulence", str(tmp_path / "turb" / "turbulence.h5"), "--stations", "WR00,WR04,WR08",
                 "--out", str(tmp_path / "report")]) == 0
    text = (tmp_path / "report" / "report.md").read_text()
    for heading in ("## Envelope", "## Critical cases", "## Flutter", "## Continuous turbulence"):
        assert heading in text
    assert "| WR00 | Mx | max |" in text and "`mtow-mid-h0-VC-gust-" in text and "PARTIAL" not in text
    assert flexjax.campaign.made_from(tmp_path / "report" / "report.md", camp / "sweep.h5")["done"] == 4
    for figure in ("station_envelope.png", "potato_Fz_My.png", "report_flutter.png", "report_a_bar.png"):
        assert f"({figure})" in text and (tmp_path / "report" / figure).stat().st_size > 1000


def _check_load_sets(bdf, data):
    """pyNastran reads every set; each sums to zero force and moment (about
    the basic origin) relative to its own scale; the CSV names the critical
    case of every station, component and sign."""
    import csv

    from pyNastran.bdf.bdf import BDF

    deck = BDF(debug=False)
    deck.read_bdf(str(bdf), punch=True, xref=False)
    model = data.model(0)
    basic = np.diag([-1.0, 1.0, -1.0])  # body axes to Nastran's basic (x aft, z up)
    position = dict(zip(np.asarray(model.structure.grid_id).tolist(), np.asarray(model.structure.position) @ basic))
    assert len(deck.loads) > 1
    for sid, cards in deck.loads.items():
        force, moment, scale_f, scale_m = np.zeros(3), np.zeros(3), 0.0, 0.0
        for card in cards:
            vector = card.mag * np.asarray(card.xyz, float)
            assert card.cid == 0
            r = position[card.node_id]
            if card.type == "FORCE":
                force += vector
                moment += np.cross(r, vector)
                scale_f += np.linalg.norm(vector)
                scale_m += np.linalg.norm(r) * np.linalg.norm(vector)
            else:
                assert card.type == "MOMENT"
                moment += vector
                scale_m += np.linalg.norm(vector)
        assert np.linalg.norm(force) < 1e-6 * scale_f and np.linalg.norm(moment) < 1e-6 * scale_m, sid
    with open(bdf.with_suffix(".csv")) as f:
        rows = list(csv.DictReader(line for line in f if not line.startswith("#")))
    assert len(rows) == 2 * 6 * len(data.station_names)
    assert {r["label"] for r in rows} <= set(data.case_names)
    assert {int(r["load_set"]) for r in rows} == set(deck.loads)


def test_v_a_and_v_b_given_in_the_aircraft_file(own_aircraft, tmp_path):
    """V_A and V_B given (EAS) instead of derived from C_L,max: the Mach
    numbers the campaign flies at altitude, each not above V_C; derived
    where not given; a V_A above V_D refused by name."""
    flexjax.save_model(own_aircraft, tmp_path / "own.h5")
    text = BASE.replace("mc = 0.45\n", "mc = 0.45\nva_eas_m_s = 90.0\nvb_eas_m_s = 160.0\n")
    (tmp_path / "own.toml").write_text(text + '[mass_cases.heavy.mid]\nmodel = "own.h5"\n')
    aircraft = flexjax.campaign.load_aircraft(tmp_path / "own.toml")
    assert (aircraft.va_eas_m_s, aircraft.vb_eas_m_s) == (90.0, 160.0)
    air, sea = flexjax.aero.isa(3000.0), flexjax.aero.isa(0.0)
    va = flexjax.campaign.design_mach(aircraft, own_aircraft, "VA", 3000.0)
    assert va == pytest.approx(90.0 * float(np.sqrt(sea.density / air.density)) / float(air.speed_of_sound), rel=1e-12)
    vb = flexjax.campaign.design_mach(aircraft, own_aircraft, "VB", 3000.0)  # 160 m/s EAS, above V_C: V_C instead
    assert vb == pytest.approx(float(aircraft.design_speeds.mach("VC", 3000.0)), rel=1e-12)
    (tmp_path / "plain.toml").write_text(BASE + '[mass_cases.heavy.mid]\nmodel = "own.h5"\n')
    plain = flexjax.campaign.load_aircraft(tmp_path / "plain.toml")
    low = flexjax.cases.low_speeds(plain.design_speeds, float(own_aircraft.structure.total_mass),
                                   own_aircraft.aero.area_m2, own_aircraft.aero.chord_m, cl_max=1.4, lift_slope=5.0,
                                   altitude_m=3000.0)
    assert flexjax.campaign.design_mach(plain, own_aircraft, "VA", 3000.0) == pytest.approx(
        float(low["va_tas"]) / float(air.speed_of_sound), rel=1e-12)
    (tmp_path / "fast.toml").write_text(text.replace("va_eas_m_s = 90.0", "va_eas_m_s = 900.0")
                                        + '[mass_cases.heavy.mid]\nmodel = "own.h5"\n')
    with pytest.raises(flexjax.InputError, match="va_eas_m_s = 900.0"):
        flexjax.campaign.load_aircraft(tmp_path / "fast.toml")
