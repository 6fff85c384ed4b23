"""Path following through snap-back (issue 13): dissipation-based arc length and indirect (gauge)
control in the secant driver (latticefrac.fracture.control, latticefrac.fracture.indirect), the
curve they report, and the refusals of what they cannot do."""

import json

import numpy as np
import pytest

from latticefrac.cli import main
from latticefrac.errors import InputError
from latticefrac.fracture import FractureProblem, execute
from latticefrac.fracture.indirect import run_cmod, run_dissipation
from latticefrac.params import resolve
from latticefrac.scenes import get
from latticefrac.scenes.fracture import PanelParams, TensionParams, panel_problem, tension_problem

# l_ch = G_f E_n / f_n^2 = 15 mm < 40 mm: the bar snaps back (its one-layer curve turns back)
SNAP_BACK_BAR = {"width": 4.0, "height": 40.0, "spacing": 2.0, "fracture_energy": 0.0006, "steps": 40}
TIGHT = 1e-5
"""residual_tolerance of the snap-back bar runs: at the default 1e-3 the residual left in each step
lets the weak layer open unevenly (the kappa it leaves is irreversible), 2-7 % off the one-layer
curve; at 1e-5 the runs follow it to round-off, in fewer iterations."""


def bar_run(control: str, **more):
    scene = get("tension-fracture")
    p = resolve(scene.params, {**SNAP_BACK_BAR, "control": control, "residual_tolerance": TIGHT, **more})
    return scene.run(p)


def snapped_back(curve: dict) -> bool:
    d, load = np.array(curve["displacement"]), np.array(curve["load"])
    top = int(np.argmax(load))
    return bool(d[top:].min() < 0.9 * d[top])


@pytest.mark.parametrize("law", ["linear", "exponential"])
def test_dissipation_control_follows_the_snap_back_bar_to_its_analytic_curve(law):
    s = bar_run("dissipation", law=law, final_displacement=0.02).summary
    assert s["all_converged"] and s["control"]["mode"] == "dissipation"
    assert snapped_back(s["curve"])
    # each step against the one-layer curve at the step's weak-layer opening (gauge crack_opening)
    assert s["max_load_error_vs_analytic"] < 0.01
    assert s["max_displacement_error_vs_analytic"] < 0.01
    assert s["peak_load"] == pytest.approx(max(s["analytic_load"]), rel=1e-6)
    assert s["max_energy_balance_error"] < 0.01
    assert s["curve"]["load"][-1] < 0.05 * s["peak_load"]
    control = np.array(s["curve"]["control"])
    assert control[0] == 0.0 and (np.diff(control) >= 0).all() and control[-1] > 0
    assert s["curve"]["load_factor"] == s["curve"]["displacement"] == s["curve"]["imposed_displacement"]
    # the dissipated energy after each step: nondecreasing, and once the steps are dissipation
    # controlled (from the sixth here) the controlled quantity itself
    dissipated = np.array(s["curve"]["dissipated_energy"])
    assert dissipated[-1] == s["dissipated_energy"] and (np.diff(dissipated) >= 0).all()
    np.testing.assert_allclose(dissipated[6:], control[6:], rtol=1e-6)


def test_cmod_control_follows_the_snap_back_bar_and_steps_to_the_first_crack():
    s = bar_run("cmod", cmod_final=0.004, final_displacement=0.02).summary
    assert s["all_converged"] and s["control"] == {"mode": "cmod", "quantity": "gauge reading", "unit": "mm"}
    assert snapped_back(s["curve"])
    assert s["max_load_error_vs_analytic"] < 0.01 and s["max_displacement_error_vs_analytic"] < 0.01
    assert s["peak_load"] == pytest.approx(max(s["analytic_load"]), rel=1e-6)  # the onset step
    opening = np.array(s["curve"]["crack_opening"])
    assert s["steps"] == 41 and opening[-1] == pytest.approx(0.004) and (np.diff(opening) > 0).all()
    np.testing.assert_allclose(s["curve"]["control"], opening, rtol=1e-9)
    assert s["max_energy_balance_error"] < 0.02


def test_events_report_the_gauges_and_the_load_factor_as_control():
    s = bar_run("events", teeth=20, final_displacement=0.01).summary
    assert s["control"]["mode"] == "events" and s["curve"]["control"] == s["curve"]["load_factor"]
    assert len(s["curve"]["crack_opening"]) == s["steps"] and max(s["curve"]["crack_opening"]) > 0
    dissipated = np.array(s["curve"]["dissipated_energy"])
    assert len(dissipated) == s["steps"] and dissipated[-1] == s["dissipated_energy"] > 0
    assert (np.diff(dissipated) >= 0).all()  # each event lowers a tooth: energy is only released


def small_panel(**more) -> FractureProblem:
    p = PanelParams(width=30.0, height=30.0, notch_depth=3.0, notch_width=3.0, min_distance=3.0, **more)
    return panel_problem(p)


def test_dissipation_control_on_a_notched_panel_matches_displacement_control():
    problem = small_panel(steps=60, final_displacement=0.012)
    by_displacement, _, _ = execute(problem, "auto", keep="scalars")
    by_dissipation, _, _ = execute(problem, "auto", keep="scalars", control="dissipation")
    assert all(s.converged for s in by_displacement) and all(s.converged for s in by_dissipation)
    for run in (by_displacement, by_dissipation):
        assert max(abs(s.energy_balance_error) for s in run) < 0.01
    d = np.array([s.imposed_displacement for s in by_dissipation])
    assert (np.diff(d) > 0).all()  # this panel does not snap back: both controls can follow it
    energy = np.array([s.dissipated_energy for s in by_dissipation])
    for s in by_displacement[20::10]:
        if d[0] < s.imposed_displacement < d[-1]:
            assert np.interp(s.imposed_displacement, d, energy) == pytest.approx(s.dissipated_energy, rel=0.01)
    peak = max(s.load for s in by_displacement)
    assert max(s.load for s in by_dissipation) == pytest.approx(peak, rel=0.01)


def test_refusals_name_the_problem():
    problem = small_panel(steps=5)
    with pytest.raises(InputError, match="control 'cmod' needs a gauge"):
        execute(problem, "auto", control="cmod", control_options={"final": 0.01})
    with pytest.raises(InputError, match="does not take the options \\['teeth'\\]"):
        execute(problem, "auto", control="dissipation", control_options={"teeth": 5})
    with pytest.raises(InputError, match="control must be one of"):
        execute(problem, "auto", control="arc-length")
    bar, _, _ = tension_problem(TensionParams(steps=5))
    with pytest.raises(InputError, match="cmod_final"):
        run_cmod(bar)
    with pytest.raises(InputError, match="control_gauge 'cmod' is not a gauge"):
        run_cmod(bar, gauge="cmod", final=0.01)
    with pytest.raises(InputError, match="the sign the gauge moves with"):
        run_cmod(bar, final=-0.01)
    with pytest.raises(InputError, match="dissipation_increment must be a positive"):
        run_dissipation(bar, increment=-1.0)
    pulled_back = FractureProblem(**{**vars(bar), "targets": np.array([0.001, -0.001])})
    with pytest.raises(InputError, match="positive imposed displacements"):
        run_dissipation(pulled_back)
    with pytest.raises(InputError, match="applies to control=cmod only"):
        resolve(get("tension-fracture").params, {"cmod_final": 0.1})


def test_cli_runs_the_bar_under_dissipation(tmp_path):
    out = tmp_path / "bar.json"
    sets = [f"{k}={v}" for k, v in {**SNAP_BACK_BAR, "control": "dissipation", "residual_tolerance": TIGHT}.items()]
    assert main(["run", "tension-fracture", "--json", str(out)] + [x for kv in sets for x in ("--set", kv)]) == 0
    summary = json.loads(out.read_text())
    assert summary["control"]["mode"] == "dissipation" and snapped_back(summary["curve"])
