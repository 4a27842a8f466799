"""``mrpquad tune``: the Pareto front, the constraints of the chosen point, the vehicle file it
writes (round trip, fingerprint), and its refusals of bad options."""

from __future__ import annotations

import csv
import dataclasses
import itertools
import json
import math
import tomllib
import warnings

import numpy as np
import pytest

from mrpquad_ctrl.analysis.pareto import pareto_front
from mrpquad_ctrl.cli import main
from mrpquad_ctrl.errors import ParameterError, StaleGainsWarning
from mrpquad_ctrl.params import ControllerParams
from mrpquad_ctrl.vehicle_file import tuning_record, with_tuned_gains
from mrpquad_ctrl.vehicles import CONTROLLER_KEYS, _data_dir, fingerprint, load_vehicle

CF_TEXT = _data_dir().joinpath("crazyflie.toml").read_text(encoding="utf-8")


def _brute_front(err, mar):
    """The definition: finite points that no other point dominates (first of equal ones)."""
    out = []
    for i, (e, m) in enumerate(zip(err, mar)):
        if not (math.isfinite(e) and math.isfinite(m)):
            continue
        dominated = any(math.isfinite(e2) and math.isfinite(m2) and e2 <= e and m2 >= m
                        and (e2 < e or m2 > m) for e2, m2 in zip(err, mar))
        dup_before = any((err[j], mar[j]) == (e, m) for j in range(i))
        if not dominated and not dup_before:
            out.append(i)
    return sorted(out, key=lambda i: err[i])


@pytest.mark.parametrize("seed", range(40))
def test_pareto_front_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 30))
    # a coarse value set makes ties in either objective common
    err = [float(x) for x in rng.choice([0.1, 0.2, 0.3, 0.5, 1.0, math.inf], n)]
    mar = [float(x) for x in rng.choice([1.0, 2.0, 2.5, 3.0, math.nan, 4.0], n)]
    assert pareto_front(err, mar) == _brute_front(err, mar)


def test_pareto_front_on_a_tiny_gain_grid_is_non_dominated():
    """Brute force over every pair of a small product grid of (error, margin) values."""
    err, mar = zip(*itertools.product([0.3, 0.1, 0.2], [2.0, 3.5, 1.0]))
    front = pareto_front(err, mar)
    assert [(err[i], mar[i]) for i in front] == [(0.1, 3.5)]
    with pytest.raises(ValueError, match="same length"):
        pareto_front([1.0], [1.0, 2.0])


# --------------------------------------------------------------------------------------
# one tiny search, through the command line, shared by the tests below
# --------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def tuned(tmp_path_factory):
    base = tmp_path_factory.mktemp("tune")
    vfile = base / "cf.toml"
    vfile.write_text(CF_TEXT, encoding="utf-8")
    out = base / "out"
    rc = main(["-q", "tune", "--vehicle", str(vfile), "--grid", "tiny", "--out", str(out),
               "--global-runs", "3", "--write-vehicle", str(vfile)])
    return rc, out, vfile, json.loads((out / "report.json").read_text())


def test_tune_reports_every_candidate_and_a_non_dominated_front(tuned):
    rc, out, _, d = tuned
    from mrpquad_ctrl.tune_grids import grid_size

    assert d["n_candidates"] == len(d["candidates"]) == grid_size("tiny")
    assert {"report.md", "report.json", "front.csv", "front.json", "pareto.png"} <= {
        p.name for p in out.iterdir()}
    cands = d["candidates"]
    elig = [c for c in cands if not set(c["failed"]) - {"output_margin", "recheck"}]
    err = [c["score"] for c in elig]
    mar = [c["output_disk_gm_db"] for c in elig]
    assert [elig[i]["name"] for i in _brute_front(err, mar)] == d["front"]
    rows = list(csv.DictReader((out / "front.csv").open()))
    assert [r["name"] for r in rows if r["on_front"] == "1"] == sorted(
        d["front"], key=lambda n: [r["name"] for r in rows].index(n))
    assert json.loads((out / "front.json").read_text())["chosen"] == d["chosen"]["name"]
    # the chosen point is the best score among the feasible ones, and exit 0 says it is
    feas = [c for c in cands if c["feasible"]]
    assert rc == (0 if feas else 1)
    if feas:
        assert d["chosen"]["score"] == min(c["score"] for c in feas)


def test_global_columns_are_the_campaign_of_the_same_gains(tuned):
    """front.csv's global columns, for every candidate that met the margin bars, are what a
    campaign of ``global_crazyflie`` with those gains gives (run_campaign, the metrics
    themselves), and the rule and lee_se3 flew the same starts."""
    from mrpquad_ctrl.analysis.tune import rule_params
    from mrpquad_ctrl.campaigns.campaign import run_campaign
    from mrpquad_ctrl.scenarios import get_scenario

    _, out, _, d = tuned
    rows = {r["name"]: r for r in csv.DictReader((out / "front.csv").open())}
    flown = [c for c in d["candidates"] if c["global_recovery"] is not None]
    assert flown, "no candidate reached the global campaign"
    for c in flown:
        assert "output_margin" not in c["failed"] and c["global_recovery"]["runs"] == 3
        row = rows[c["name"]]
        prm = rule_params(load_vehicle("crazyflie")).replace(**c["gains"])
        m = run_campaign(get_scenario("global_crazyflie", prm), ["mrp_hybrid"], 3,
                         seed=0).metrics["mrp_hybrid"]
        assert float(row["global_success_rate"]) == pytest.approx(np.mean(m["success"]))
        assert float(row["global_settle_median_s"]) == pytest.approx(
            np.nanmedian(m["settle_time"]))
        assert float(row["global_excursion_q99_m"]) == pytest.approx(
            np.quantile(m["max_pos_err"], 0.99))
        assert ("global" in c["failed"]) == (np.mean(m["success"]) < 1.0)
    for c in d["candidates"]:
        if c["global_recovery"] is None:
            assert rows[c["name"]]["global_success_rate"] == ""
    assert set(d["global_baseline"]) == {"rule", "lee_se3"}
    assert all(g["runs"] == 3 and g["seed"] == 0 for g in d["global_baseline"].values())
    assert "Global starts (3 runs of global_crazyflie" in (out / "report.md").read_text()


def test_global_constraint_rejects_a_candidate_that_does_not_recover(monkeypatch):
    """A known-failing configuration (k_p / 10: not within 5 cm after 20 s from a global
    start) flown as every grid candidate's global campaign: each is refused (``global``),
    none is chosen, the front holds none of them, and the rule's own campaign recovers."""
    from mrpquad_ctrl.analysis import tune

    real = tune.fly_global

    def slow(vehicle, params, runs, **kw):  # the candidates fly the failing gains
        return real(vehicle, params.replace(k_p=0.1 * params.k_p,
                                            k_i=0.01 * params.k_i), runs, **kw)

    monkeypatch.setattr(tune, "fly_global", slow)
    res = tune.tune_vehicle("crazyflie", grid="tiny", global_runs=2, omega_points=61,
                            recheck_baseline=False)
    flown = [c for c in res.candidates if c.global_recovery is not None]
    assert flown
    for c in flown:
        assert c.global_recovery.failures == 2 and "global" in c.failed
        assert c.global_recovery.incomplete == 0  # too slow, not diverged: k_p / 10
        assert not c.feasible and not c.eligible and not c.on_front
    assert not res.meets_constraints
    monkeypatch.setattr(tune, "fly_global", real)
    assert real(load_vehicle("crazyflie"), tune.rule_params(load_vehicle("crazyflie")),
                2)["mrp_hybrid"].recovers


def test_chosen_gains_meet_the_constraints_in_an_independent_linearize(tuned, tmp_path):
    """The written vehicle file, analysed by ``mrpquad linearize --vehicle FILE``."""
    _, _, vfile, d = tuned
    if not d["meets_constraints"]:
        pytest.fail(f"tiny grid found no feasible point: {d['failed_counts']}")
    out = tmp_path / "lin"
    main(["-q", "linearize", "--vehicle", str(vfile), "--gains", "vehicle", "--no-figures",
          "--out", str(out)])
    r = json.loads((out / "report.json").read_text())
    ml = r["sampled"]["multiloop_disk_margins"]
    assert ml["input"]["gm_db"] >= 6.0 and ml["input"]["pm_deg"] >= 35.0
    assert ml["output"]["gm_db"] >= 3.5 and ml["output"]["pm_deg"] >= 22.0
    # and the numbers the tuning claims are those numbers
    rec = tomllib.loads(vfile.read_text())["tuning"]
    assert rec["output_disk_gm_db"] == pytest.approx(ml["output"]["gm_db"], rel=1e-6)
    assert rec["input_disk_gm_db"] == pytest.approx(ml["input"]["gm_db"], rel=1e-6)


def test_written_vehicle_round_trips_with_the_chosen_gains(tuned):
    _, _, vfile, d = tuned
    v = load_vehicle(str(vfile))
    cf = load_vehicle("crazyflie")  # the physical data are untouched
    assert fingerprint(v) == fingerprint(cf) and (v.name, v.description) == (cf.name,
                                                                             cf.description)
    with warnings.catch_warnings():
        warnings.simplefilter("error", StaleGainsWarning)
        p = ControllerParams.for_vehicle(v)
    for k, x in d["chosen"]["gains"].items():
        assert getattr(p, k) == x, k
    text = vfile.read_text()
    assert v.tuning["command"].startswith("mrpquad -q tune --vehicle ")
    assert v.tuning["fingerprint"] == fingerprint(v)
    # nothing written by hand is lost: every line of the original is there, as it was or
    # (the old [controller] table) as a comment
    # (the machine-written [tuning] record is replaced)
    lines = set(text.splitlines())
    for ln in CF_TEXT.split("\n[tuning]")[0].splitlines():
        if ln.strip():
            assert ln in lines or "# " + ln in lines or "#" + ln in lines, ln


# --------------------------------------------------------------------------------------
# fingerprint and stale gains (no search needed)
# --------------------------------------------------------------------------------------

GAINS = {**{k: getattr(ControllerParams.for_vehicle("crazyflie"), k) for k in CONTROLLER_KEYS},
         "k_p": 1.5, "k_omega": 2.5e-4}


def _written(tmp_path, text=CF_TEXT):
    v = load_vehicle("crazyflie")
    new = with_tuned_gains(text, GAINS, tuning_record(v, "mrpquad tune --vehicle crazyflie"))
    path = tmp_path / "v.toml"
    path.write_text(new, encoding="utf-8")
    return path, new


def test_tuned_gains_used_while_the_fingerprint_matches(tmp_path):
    path, _ = _written(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("error", StaleGainsWarning)
        p = ControllerParams.for_vehicle(str(path))
    assert p.k_p == 1.5 and p.k_omega == 2.5e-4
    assert load_vehicle(str(path)).controller == {k: float(x) for k, x in GAINS.items()}


@pytest.mark.parametrize("edit", ["file", "object"])
def test_stale_gains_fall_back_to_the_rule_with_a_warning(tmp_path, edit):
    """A raised tau_m (last round's bug: stored gains kept, the vehicle failed)."""
    path, text = _written(tmp_path)
    if edit == "file":
        new = text.replace("tau_m = 0.072 ", "tau_m = 0.1   ", 1)
        assert new != text
        path.write_text(new, encoding="utf-8")
        v = load_vehicle(str(path))
    else:
        v = dataclasses.replace(load_vehicle(str(path)), tau_m=0.1)
    with pytest.warns(StaleGainsWarning, match=r"tau_m 0\.072 -> 0\.1"):
        p = ControllerParams.for_vehicle(v)
    rule = ControllerParams.recommended(v.mass, v.inertia, 0.1, **v.drag_feedforward)
    assert p == rule and p.k_p != 1.5 and p.tau_c == 0.1


def test_hand_written_gains_are_used_as_they_are():
    """No [tuning] record (the paper preset): its gains, no fingerprint check, no warning."""
    v = dataclasses.replace(load_vehicle("paper"), mass=0.5)
    with warnings.catch_warnings():
        warnings.simplefilter("error", StaleGainsWarning)
        p = ControllerParams.for_vehicle(v)
    assert (p.k_p, p.k_v, p.k_q, p.k_i) == (6.0, 3.0, 1.0, 0.0)


def test_fingerprint_sees_every_physical_value_and_ignores_the_rest():
    v = load_vehicle("crazyflie")
    assert fingerprint(dataclasses.replace(v, name="x", description="y",
                                           controller={"k_p": 9.0})) == fingerprint(v)
    for f, val in (("mass", 0.031), ("tau_m", 0.0721), ("k_d", 1.1e-6),
                   ("speed_max", 2400.0), ("mixer", "+")):
        assert fingerprint(dataclasses.replace(v, **{f: val})) != fingerprint(v), f


def test_vehicle_file_writer_refusals(tmp_path):
    v = load_vehicle("crazyflie")
    rec = tuning_record(v, "cmd")
    with pytest.raises(ParameterError, match="unknown gains"):
        with_tuned_gains(CF_TEXT, {"k_x": 1.0}, rec)
    with pytest.raises(ParameterError, match="not valid TOML"):
        with_tuned_gains("name = ", GAINS, rec)
    path, text = _written(tmp_path)
    bad = text.replace('command = "mrpquad tune --vehicle crazyflie"\n', "")
    path.write_text(bad, encoding="utf-8")
    with pytest.raises(ParameterError, match="lacks 'command'"):
        load_vehicle(str(path))
    # a second write keeps the first write's table as comments and replaces [tuning]
    again = with_tuned_gains(text, {**GAINS, "k_p": 1.25}, rec)
    d = tomllib.loads(again)
    assert d["controller"]["k_p"] == 1.25 and d["tuning"]["command"] == "cmd"
    assert "# k_p = 1.5" in again


# --------------------------------------------------------------------------------------
# command-line refusals (before any search)
# --------------------------------------------------------------------------------------

@pytest.mark.parametrize("args, needle", [
    (["--grid", "huge"], "invalid choice: 'huge'"),
    (["--dt", "-1"], "--dt"),
    (["--dt", "0.5"], "--dt must be at most"),
    (["--global-runs", "-1"], "--global-runs must be an integer >= 0"),
    (["--global-runs", "two"], "invalid int value"),
    (["--write-vehicle", "gains.txt"], "--write-vehicle must name a .toml file"),
    (["--write-vehicle", "nodir/x.toml"], "does not exist"),
])
def test_tune_cli_refuses_bad_options(tmp_path, capsys, monkeypatch, args, needle):
    monkeypatch.chdir(tmp_path)
    rc = main(["-q", "tune", "--vehicle", "crazyflie", "--out", "o", *args])
    assert rc == 2
    assert needle in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_tune_cli_refuses_to_replace_another_vehicle_file(tmp_path, capsys):
    other = tmp_path / "other.toml"
    other.write_text(CF_TEXT, encoding="utf-8")
    rc = main(["-q", "tune", "--vehicle", "crazyflie", "--out", str(tmp_path / "o"),
               "--write-vehicle", str(other)])
    assert rc == 2 and "add --overwrite" in capsys.readouterr().err
    assert other.read_text() == CF_TEXT
    assert main(["-q", "tune", "--vehicle", "paper", "--out", str(tmp_path / "p")]) == 2
    assert "no rotor model" in capsys.readouterr().err
