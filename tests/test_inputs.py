"""Inputs that cannot hurt: non-finite input values, profiles above the ECU's Nyquist frequency,
chirps that end before they start, runs too long for the memory, and decimation of long runs."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from ceps_ctrl import closed_loop
from ceps_ctrl import params as param_sets
from ceps_ctrl.closed_loop import SimOptions
from ceps_ctrl.errors import ParameterError, SimulationError
from controllers import standard_map
from plant.ceps import load_params, state_scales
from studies import profiles as prof
from studies import scenario as sim_scenario
from studies.cli import main
from studies.runner import closed_loop_for, simulate

SCENARIO = Path("studies/scenarios/sine_steer.toml")
MiB = 1024**2


@pytest.fixture(scope="module")
def setup():
    sc = sim_scenario.load(SCENARIO)
    plant = param_sets.replace(load_params(), **{"rack_port.k_ld": sc.rack.k_ld})
    return sc, plant, standard_map.law()


def _scenario(tmp_path: Path, *edits: tuple[str, str]) -> Path:
    text = SCENARIO.read_text()
    for old, new in edits:
        assert old in text
        text = text.replace(old, new, 1)
    path = tmp_path / "s.toml"
    path.write_text(text)
    return path


# ------------------------------------------------------------- non-finite inputs
def test_nan_in_an_input_names_it_and_its_first_time(setup):
    sc, plant, ctrl = setup

    def bad(t):
        T = np.where(t >= 0.0123, np.nan, np.sin(t))
        return {"T_drv": T, "F_ld": 0 * t, "v_veh": 0 * t}

    with pytest.raises(SimulationError) as err:
        simulate(plant, ctrl, 0.3, bad)
    # the first ECU sample at or after 0.0123 s is t = 13 ms
    assert "input T_drv is nan at t = 0.013 s (its first non-finite value)" in str(err.value)


def test_inf_in_a_later_chunk_is_found_at_its_time(setup):
    """An infinite rack force from 0.7 s: found in the second chunk of 500 samples, at 0.7 s."""
    sc, plant, ctrl = setup

    def bad(t):
        return {"T_drv": 0 * t, "F_ld": np.where(t >= 0.7 - 1e-12, -np.inf, 0.0), "v_veh": 0 * t}

    with pytest.raises(SimulationError, match=r"input F_ld is -inf at t = 0\.7 s"):
        simulate(plant, ctrl, 1.0, bad)


# ---------------------------------------------------------- profile rules
DRIVER_TIMES = 'f_end = "0 Hz"\nt_start = "0 s"\nt_end = "0 s"'  # the first profile: driver_torque
CHIRP_0_TO_5 = (DRIVER_TIMES, 'f_end = "5 Hz"\nt_start = "2 s"\nt_end = "1 s"')
CHIRP_TO_600 = (DRIVER_TIMES, 'f_end = "600 Hz"\nt_start = "0 s"\nt_end = "1 s"')
CHIRP_TIMES = ('t_end = "0 s"', 't_end = "1 s"')
TO_CHIRP = ('kind = "sine"', 'kind = "chirp"')
NO_FREQUENCY = ('frequency = "1 Hz"', 'frequency = "0 Hz"')


def test_chirp_that_ends_before_it_starts_is_refused(tmp_path):
    with pytest.raises(ParameterError) as err:
        sim_scenario.load(_scenario(tmp_path, TO_CHIRP, CHIRP_0_TO_5))
    assert err.value.problems == [
        "driver_torque.t_end: a chirp must end after it starts (t_end 1 s, t_start 2 s); "
        "allowed t_end > t_start"
    ]


def test_chirp_and_sine_without_a_frequency_are_refused(tmp_path):
    with pytest.raises(ParameterError) as err:
        sim_scenario.load(_scenario(tmp_path, TO_CHIRP, NO_FREQUENCY, CHIRP_TIMES))
    assert err.value.problems == [
        "driver_torque.f_end: a chirp from 0 Hz to 0 Hz is a constant 0; "
        "allowed frequency > 0 Hz or f_end > 0 Hz"
    ]
    with pytest.raises(ParameterError) as err:
        sim_scenario.load(_scenario(tmp_path, NO_FREQUENCY))
    assert err.value.problems == [
        "driver_torque.frequency: a sine needs a frequency above 0 Hz (got 0 Hz, a constant 0); "
        "allowed frequency > 0 Hz"
    ]


def test_a_valid_chirp_sweeps_from_f_to_f_end():
    """Instantaneous frequency of the chirp (zero-crossing spacing) starts near f and ends near f_end."""
    c = param_sets.load(
        prof.DriverTorque,
        {"kind": "chirp", "amplitude": 1.0, "offset": 0.0, "frequency": 2.0, "f_end": 10.0,
         "t_start": 1.0, "t_end": 3.0},
    )  # fmt: skip
    t = np.linspace(0, 4, 400001)
    s = prof.evaluate(c, t)
    assert np.all(s[t < 1.0] == 0) and np.all(s[t > 3.0] == 0)
    on = (t > 1.0) & (t < 3.0)
    tz = t[on][1:][np.diff(np.signbit(s[on])) != 0]
    f_inst = 0.5 / np.diff(tz)  # half a period between zero crossings
    # linear sweep: f(t) = 2 + 4 (t - 1) Hz, at the midpoints of the crossings
    mid = 0.5 * (tz[1:] + tz[:-1])
    assert len(tz) > 20 and np.allclose(f_inst, 2 + 4 * (mid - 1), rtol=2e-2)


@pytest.mark.parametrize(
    ("edit", "field", "value"),
    [
        (('frequency = "1 Hz"', 'frequency = "1e6 Hz"'), "frequency", "1e+06"),
        (('frequency = "1 Hz"', 'frequency = "500 Hz"'), "frequency", "500"),
    ],
)
def test_sine_at_or_above_nyquist_is_refused_by_name(tmp_path, edit, field, value):
    sc = sim_scenario.load(_scenario(tmp_path, edit))
    with pytest.raises(ParameterError) as err:
        sim_scenario.check_inputs(sc, 1000.0)
    assert err.value.problems == [
        f"driver_torque.{field}: {value} Hz is at or above the Nyquist frequency 500 Hz of the ECU "
        f"(rate 1000 Hz), where the sampled input aliases; allowed {field} < 500 Hz"
    ]


def test_nyquist_check_is_against_the_ecu_rate(tmp_path):
    """499 Hz passes at 1 kHz; a chirp ending at 600 Hz is refused at 1 kHz, accepted at 2 kHz."""
    sim_scenario.check_inputs(
        sim_scenario.load(_scenario(tmp_path, ('frequency = "1 Hz"', 'frequency = "499 Hz"'))), 1000.0
    )
    chirp = sim_scenario.load(_scenario(tmp_path, TO_CHIRP, CHIRP_TO_600))
    with pytest.raises(ParameterError, match=r"driver_torque\.f_end: 600 Hz .* allowed f_end < 500 Hz"):
        sim_scenario.check_inputs(chirp, 1000.0)
    sim_scenario.check_inputs(chirp, 2000.0)


def test_simulate_cli_refuses_aliasing_input_before_simulating(tmp_path, capsys, monkeypatch):
    import studies.runner

    calls = []
    monkeypatch.setattr(studies.runner, "simulate", lambda *a, **k: calls.append(a))
    path = _scenario(tmp_path, ('frequency = "1 Hz"', 'frequency = "1e6 Hz"'))
    assert main(["simulate", str(path), "--out", str(tmp_path / "o")]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and err[0].startswith("error:") and "driver_torque.frequency: 1e+06 Hz" in err[0]
    assert calls == [] and not (tmp_path / "o").exists()


def test_angle_rate_is_the_derivative_of_the_angle():
    """omega_ref of an angle-driven scenario: central differences of sin are cos within h^2/6,
    the one-sided ends within h/2 (Taylor remainders; the derivatives of sin are at most 1)."""
    h = 1e-3
    t = np.arange(0, 1, h)
    v = sim_scenario._rate(np.sin(t), t)
    assert np.max(np.abs(v[1:-1] - np.cos(t[1:-1]))) <= h**2 / 6 * (1 + 1e-6)
    assert abs(v[0] - 1.0) <= h / 2 and abs(v[-1] - np.cos(t[-1])) <= h / 2


# -------------------------------------------------------------- memory
def _need_and_available(msg: str) -> tuple[float, float]:
    units = {"B": 1, "KiB": 1024, "MiB": MiB, "GiB": 1024**3, "TiB": 1024**4}
    m = re.search(r"need ([\d.]+) (\w+) of memory .* and ([\d.]+) (\w+) is available", msg)
    assert m, msg
    return float(m[1]) * units[m[2]], float(m[3]) * units[m[4]]


def test_run_too_large_for_memory_is_refused_before_compiling(setup, monkeypatch):
    sc, plant, ctrl = setup
    cl = closed_loop_for(plant, ctrl, "torque", SimOptions())
    monkeypatch.setattr(closed_loop, "available_memory", lambda: 4 * MiB)
    monkeypatch.setattr(cl, "compile", lambda: pytest.fail("compiled although the run cannot fit"))
    m = cl.plant
    with pytest.raises(SimulationError) as err:
        cl.run(20.0, sim_scenario.profiles(sc), m.pvec(plant), ctrl.pc)
    need, avail = _need_and_available(str(err.value))
    # 20 000 samples of the plant outputs alone are 20 000 * ny * 8 bytes
    assert need >= 20_000 * m.ny * 8 and avail == 4 * MiB
    assert "20000 samples of 20 s at 1000 Hz" in str(err.value)


def test_the_decimation_the_message_suggests_fits(setup, monkeypatch):
    sc, plant, ctrl = setup
    monkeypatch.setattr(closed_loop, "available_memory", lambda: 4 * MiB)
    cl = closed_loop_for(plant, ctrl, "torque", SimOptions())
    with pytest.raises(SimulationError) as err:
        cl.run(20.0, sim_scenario.profiles(sc), cl.plant.pvec(plant), ctrl.pc)
    k = int(re.search(r"decimate = (\d+) or more would fit", str(err.value))[1])
    assert k > 1

    class Compiled(Exception):
        pass

    for every, fits in ((k, True), (k - 1, False)):
        dec = closed_loop_for(plant, ctrl, "torque", SimOptions(decimate=every))
        monkeypatch.setattr(dec, "compile", lambda: (_ for _ in ()).throw(Compiled()))
        with pytest.raises(Compiled if fits else SimulationError):
            dec.run(20.0, sim_scenario.profiles(sc), dec.plant.pvec(plant), ctrl.pc)


def test_a_million_seconds_at_1_khz_is_refused_with_real_memory(setup):
    sc, plant, ctrl = setup
    cl = closed_loop_for(plant, ctrl, "torque", SimOptions())
    bound = 1e9 * cl.plant.ny * 8  # the plant outputs of 1e9 samples, at least
    avail = closed_loop.available_memory()
    if avail is None or avail > bound:
        pytest.skip("this machine could hold it")
    with pytest.raises(SimulationError, match="1000000000 samples of 1e[+]06 s at 1000 Hz"):
        cl.run(1e6, sim_scenario.profiles(sc), cl.plant.pvec(plant), ctrl.pc)


def test_memory_read_from_meminfo():
    text = Path("/proc/meminfo").read_text() if Path("/proc/meminfo").exists() else ""
    m = re.search(r"^MemAvailable:\s+(\d+) kB", text, re.M)
    if not m:
        pytest.skip("no MemAvailable here")
    got = closed_loop.available_memory()
    # the two reads are moments apart: the system's free memory moves a little
    assert got == pytest.approx(int(m[1]) * 1024, rel=0.05)


# ------------------------------------------------------------- decimation
def test_decimated_run_is_every_kth_sample_of_the_full_run(setup):
    """k = 7 (not a divisor of the 500-sample chunk), noisy torque sensor: equal bit for bit."""
    sc, plant, ctrl = setup
    noisy = param_sets.replace(plant, **{"sensors.T_tb.noise_std": 0.02})
    scale = state_scales(noisy)
    runs = {}
    for every in (1, 7):
        cl = closed_loop_for(noisy, ctrl, "torque", SimOptions(decimate=every))
        m = cl.plant
        runs[every] = cl.run(
            1.3, sim_scenario.profiles(sc), m.pvec(noisy), ctrl.pc, x_scale=m.vector("state", scale)
        )
    full, dec = runs[1], runs[7]
    assert len(full.t) == 1300 and len(dec.t) == 186  # samples 0, 7, ..., 1295
    assert np.array_equal(dec.t, full.t[::7])
    for name in full.names():
        assert np.array_equal(dec[name], full[name][::7]), name
    for name in full.states:
        assert np.array_equal(dec.states[name], full.states[name][::7]), name
    assert dec.final_state == full.final_state
    assert dec.meta["integrator"] == full.meta["integrator"]  # step counts over all samples
    assert dec.meta["output"] == {"decimate": 7, "samples_simulated": 1300, "samples_kept": 186}


def test_chunking_does_not_change_an_angle_driven_run(setup):
    """The angle port differentiates its profile (np.gradient): chunks of 97 samples give the run
    of one chunk exactly, since each chunk's inputs are evaluated with a one-sample overlap."""
    sc, plant, ctrl = setup
    angle = sim_scenario.load(SCENARIO)
    angle = param_sets.replace(angle, driver_port="angle")
    angle = param_sets.replace(angle, **{"driver_angle.kind": "sine", "driver_angle.amplitude": 0.2,
                                "driver_angle.frequency": 1.0})  # fmt: skip
    runs = []
    for chunk in (97, 2000):
        cl = closed_loop_for(plant, ctrl, "angle", SimOptions(chunk=chunk))
        m = cl.plant
        runs.append(cl.run(0.5, sim_scenario.profiles(angle), m.pvec(plant), ctrl.pc))
    for name in runs[0].names():
        assert np.array_equal(runs[0][name], runs[1][name]), name
    assert np.max(np.abs(runs[0]["theta_sw"])) > 0.1  # the rig really steers


def test_bad_decimate_is_refused(setup, tmp_path):
    sc, plant, ctrl = setup
    with pytest.raises(SimulationError, match=r"decimate 0: allowed an integer >= 1"):
        simulate(plant, ctrl, 0.1, sim_scenario.profiles(sc), options=SimOptions(decimate=0))
    with pytest.raises(ParameterError, match=r"output\.decimate: 0 is out of range: allowed >= 1"):
        sim_scenario.load(_scenario(tmp_path, ("decimate = 1", "decimate = 0")))


def test_simulate_cli_writes_every_kth_sample(tmp_path, capsys):
    """decimate = 10 over 0.2 s: 20 rows 10 ms apart, the driver torque 3 sin(2 pi t) N m at each."""
    path = _scenario(tmp_path, ('duration = "10 s"', 'duration = "0.2 s"'), ("decimate = 1", "decimate = 10"))
    out = tmp_path / "o"
    assert main(["simulate", str(path), "--out", str(out)]) == 0
    csv = out / "timeseries.csv"
    header = csv.read_text().splitlines()[0].split(",")
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    t, T_sw = data[:, 0], data[:, header.index("T_sw [N*m]")]
    assert len(t) == 20 and np.allclose(np.diff(t), 0.01, rtol=0, atol=1e-12)
    assert np.allclose(T_sw, 3.0 * np.sin(2 * np.pi * t), atol=1e-9)
