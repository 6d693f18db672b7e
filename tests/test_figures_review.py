"""Figures that do not mislead: what a figure draws beyond its model's validity is flagged, closed
forms are visible, and the compared paper Fig. 12 figures name one rack load."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant.ceps import load_params
from studies.study import StudyContext, registry


@pytest.fixture(scope="module")
def plant():
    return load_params()


def test_motor_quadrants_flags_currents_beyond_the_limit_and_marks_the_closed_forms(plant):
    """Beyond the no-load speed the back-EMF exceeds the supply: |i_m| passes i_max. Those samples are
    drawn dotted (and only those, the joins aside), the region shaded, the peak current reported, and
    the closed-form points are markers at their coordinates."""
    from studies.standard import motor_quadrants
    sc = motor_quadrants.STUDY.scenario({"speeds": 41})
    res = motor_quadrants.run(StudyContext(plant=plant, scenario=sc, progress=False))
    ax = res.figures["quadrants"].axes[0]
    i_max = plant.power_stage.i_max
    cols = res.tables["quadrants"].columns
    lines = {ln.get_label(): ln for ln in ax.lines}
    for key, sgn in (("pos", "+"), ("neg", "-")):
        over = np.abs(cols[f"i_{key}"]) > i_max * (1 + sc.limit_tolerance)
        assert over.any()  # the sweep reaches 1.5 x the no-load speed
        solid = lines[f"current target {sgn}i_max"]
        assert np.all(np.isnan(np.asarray(solid.get_ydata(), float)[over]))
        assert np.all(np.isfinite(np.asarray(solid.get_ydata(), float)[~over]))
        (dotted,) = [ln for lb, ln in lines.items() if lb.startswith(f"{sgn}i_max target, |i_m| above i_max")]
        assert dotted.get_linestyle() == ":"
        assert np.all(np.isfinite(np.asarray(dotted.get_ydata(), float)[over]))
    assert res.metrics["peak_current"].value > 2 * i_max
    cf = motor_quadrants.closed_forms(plant)
    circles = [ln for ln in ax.lines if ln.get_marker() == "o" and len(ln.get_xdata()) == 1]
    points = sorted((float(ln.get_xdata()[0]), float(ln.get_ydata()[0])) for ln in circles)
    want = sorted([(0.0, 1.0), (1.0, 0.0), (cf["omega_c"] / cf["omega_0"], 1.0)])
    assert np.allclose(np.array(points), np.array(want))
    assert ax.patches or ax.collections  # the shaded region beyond the no-load speed


def test_rack_efficiency_draws_the_deviation_from_both_closed_forms(plant):
    """The closed forms lie within a few per cent of the model, hidden under its curves: a second panel
    draws model / closed form - 1 [%] for both, and its values are the table's."""
    from studies.standard import rack_efficiency
    sc = rack_efficiency.STUDY.scenario({"loads": [500.0, 2000.0, 8000.0]})
    res = rack_efficiency.run(StudyContext(plant=plant, scenario=sc, progress=False))
    fig = res.figures["efficiency"]
    assert len(fig.axes) == 2
    dev = fig.axes[1]
    assert dev.get_ylabel().startswith("deviation from the closed form [%]")
    d = res.tables["efficiency"].columns
    lines = {ln.get_label(): ln for ln in dev.lines}
    for k, what in (("fwd", "forward"), ("back", "backward")):
        for ref in ("mesh", "guide"):
            y = np.asarray(lines[f"{what}: model / {rack_efficiency.REF_NAMES[ref]} - 1"].get_ydata(), float)
            want = 100 * (d[f"eta_{k}"] / d[f"eta_{k}_{ref}"] - 1)
            ok = d[f"valid_{k}"] > 0.5
            assert np.allclose(y[ok], want[ok])
    # above the guide's preload the closed form with guide and bearing is within 1 % of the model
    hi = d["load"] >= sc.compare_above
    assert np.all(np.abs(d["eta_fwd"] / d["eta_fwd_guide"] - 1)[hi] < 0.01)


def test_the_compared_paper_fig_12_studies_share_one_rack_load():
    """bode-direct, step-linear and lissajous are read together as 'paper Fig. 12 conditions': the
    same rack spring in each shipped scenario."""
    reg = registry()
    loads = {reg["bode-direct"].scenario().rack_load, reg["step-linear"].scenario().rack_load,
             reg["lissajous"].scenario().load.k_ld}  # fmt: skip
    assert loads == {2e6}


@pytest.mark.parametrize(("name", "sets"),
                         [("bode-direct", {"f_points": 20}), ("step-linear", {"duration": "0.1 s"})])
def test_the_linear_fig_12_figures_name_the_load_in_their_titles(plant, name, sets):
    st = registry()[name]
    res = st.run(StudyContext(plant=plant, scenario=st.scenario(sets), progress=False))
    (fig,) = res.figures.values()
    titles = " ".join([fig._suptitle.get_text() if fig._suptitle else ""] + [a.get_title() for a in fig.axes])
    assert "rack spring 2 MN/m (the paper Fig. 12 load)" in titles.replace("\n", " ")


def test_the_rack_load_in_the_titles_is_readable(plant):
    """The titles give the load as 2 MN/m, not 2e+06 N/m (a reduced lissajous run)."""
    from studies.standard import lissajous

    sc = lissajous.STUDY.scenario({"frequencies": [1.0], "paper_frequencies": [1.0], "settle": "1 s"})
    res = lissajous.run(StudyContext(plant=plant, scenario=sc, progress=False))
    title = res.figures["lissajous"]._suptitle.get_text()
    assert "rack spring 2 MN/m (the paper Fig. 12 load)" in title
    assert not math.isnan(res.metrics["torque_width_at_zero_angle_1Hz"].value)


def test_motor_steps_window_shows_the_ring_decay_and_names_it(plant):
    """The rotor on the coupling rings at sqrt(k / J_m) / 2 pi for about 1 / (zeta w) seconds: the window
    is long enough for it to die down (the last tenth of the run within 10 % of the first swing), and
    the figure says what the ring is and that the coupling damping is an assumed value."""
    from studies.standard import motor_steps
    sc = motor_steps.STUDY.scenario({"steps": [1.0]})
    f0, z0 = motor_steps.coupling_mode(plant)
    assert sc.duration > 2.0 / (z0 * 2 * math.pi * f0)
    res = motor_steps.run(StudyContext(plant=plant, scenario=sc, progress=False))
    y = res.tables["steps"].columns["T_ml_p1"]
    dev = np.abs(y - y[-len(y) // 10:].mean())
    first = dev[: len(y) // 5].max()
    assert dev[-len(y) // 10:].max() < 0.1 * first
    fig = res.figures["steps"]
    caption = " ".join(t.get_text() for t in fig.texts).replace("\n", " ")
    assert f"sqrt(k / J_m) / 2 pi = {f0:.0f} Hz" in caption and "ASSUMED" in caption
