"""Identification of a torpedo AUV steered by fins (the REMUS 100): its dive, its groups and its fit.

The true vehicle is the shipped REMUS 100 file; the fit starts from a copy with its linear damping,
its fins' lift slopes and its hull's drag coefficients 20 to 30 % off (`perturbed_start`). The dive:
the fin excitation (auvjax.identification.fin_dive), the task's sensor noise (0.05 to 0.1 per
channel, SI units) and a 0.1 m/s current. Tolerance as the thruster vehicles' (docs/identification.md
§3 and §6): every excited parameter within TOLERANCE of its true value and within Z_LIMIT of its
reported standard deviations, the current within 0.02 m/s, the held-out error below the file's.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from auvjax import vehicles
from auvjax.identification.fin_dive import make_fin_dive, make_vehicle_dive
from auvjax.identification.fit import errors, fit, make_windows, simulate_window
from auvjax.identification.log import read_log, write_log
from auvjax.identification.parameters import Parametrisation
from auvjax.identification.report import fitted_vehicle
from auvjax.vehicles.schema import check_data
from tests.identification.recovery import assert_recovered
from tests.identification.test_report import made_up_result

TOLERANCE = 0.15  # relative, on an excited parameter
Z_LIMIT = 3.0  # the error in units of the fit's own standard deviation
GROUPS = ("linear_damping", "fin_lift", "hull_drag", "current")
CURRENT = (0.1, -0.05, 0.0)
OFF = {"rudder_lift_slope": 1.25, "stern_lift_slope": 0.75, "hull_drag_coefficient": 1.3,
       "crossflow_drag_coefficient": 0.75}  # each coefficient's start over its true value
DAMPING_OFF = (0.75, 1.3, 1.3, 1.3, 0.75, 0.75)
WINDOW = 41  # 4 s at 10 Hz (docs/identification.md §6: at 2 s the roll damping is called excited and is biased)
NOISE_RMS = ((0.1**3 - 0.05**3) / (3 * 0.05)) ** 0.5  # the sensor noise's RMS: N(0, s^2), s ~ U[0.05, 0.1]


def perturbed_start() -> dict:
    data = vehicles.load("remus100")
    data["linear_damping"]["value"] = [v * f for v, f in zip(data["linear_damping"]["value"], DAMPING_OFF,
                                                             strict=True)]
    for key, factor in OFF.items():
        data["fins"][key]["value"] *= factor
    return data


def test_the_fin_dive_steers_within_its_depth_band_and_logs_the_fins_commands(tmp_path):
    data = vehicles.load("remus100")
    log = make_vehicle_dive(data, seconds=120.0, seed=0, current=CURRENT)
    assert log.command_names == ("rudder", "stern_planes", "propeller")
    assert np.all(np.abs(log.commands) <= 1.0)  # fractions of each full scale: +-15 deg, 1525 rpm
    assert log.commands[:, 2].min() >= 0.5  # the propeller always ahead: a fin vehicle must move to steer
    assert np.abs(log.commands[:, 0]).max() > 0.9 and np.mean(log.commands[:, 0] > 0) > 0.3  # both ways
    low, high = data["task"]["depth_range"]
    assert low + 10.0 < log.position[:, 2].min() and log.position[:, 2].max() < high - 5.0
    assert log.velocity[:, 0].min() > 0.8  # always under way (noise included)
    write_log(str(tmp_path / "dive.csv"), log)
    header = (tmp_path / "dive.csv").read_text().splitlines()[0].split(",")
    assert header[1:4] == ["rudder", "stern_planes", "propeller"]
    back = read_log(str(tmp_path / "dive.csv"), vehicles.load_vehicle("remus100").actuators.command_names)
    np.testing.assert_allclose(back.commands, log.commands, rtol=1e-8)


def test_a_fin_vehicle_names_its_own_groups():
    data = vehicles.load("remus100")
    with pytest.raises(ValueError, match="quadratic_damping for a vehicle of fins; choose from linear_damping.*"
                                         "fin_lift, hull_drag, hull_lift, current"):
        Parametrisation(data, ("quadratic_damping", "fin_lift"))
    with pytest.raises(ValueError, match="fin_lift for a vehicle of thrusters"):
        Parametrisation(vehicles.load("bluerov2_heavy"), ("fin_lift",))


def test_the_fins_coefficients_go_into_the_dynamics_and_the_file(tmp_path):
    data = vehicles.load("remus100")
    p = Parametrisation(data, ("fin_lift", "hull_drag"))
    params, _ = p.vehicle(jnp.zeros(p.size))
    assert float(params.fins.rudder_lift_slope) == pytest.approx(data["fins"]["rudder_lift_slope"]["value"])
    theta = np.log([1.2, 0.8, 1.1, 0.9]).astype(np.float32)
    params, _ = p.vehicle(jnp.asarray(theta))
    assert float(params.fins.stern_lift_slope) == pytest.approx(0.8 * data["fins"]["stern_lift_slope"]["value"])
    (tmp_path / "dive.csv").write_text("time\n0\n")
    written = fitted_vehicle(data, made_up_result(p, theta, np.ones(p.size, bool)), str(tmp_path / "dive.csv"))
    check_data(written, "fitted")
    assert written["fins"]["rudder_lift_slope"]["value"] == pytest.approx(1.2 * data["fins"]["rudder_lift_slope"]
                                                                          ["value"], rel=1e-6)
    assert written["fins"]["crossflow_drag_coefficient"]["identification"]["std_of"][-1] == \
        "hull_drag[crossflow_drag_coefficient]"
    assert written["fins"]["hull_lift_slope"] == data["fins"]["hull_lift_slope"]  # not fitted: unchanged


def test_the_fits_windows_are_the_dive_for_the_true_file_and_not_for_the_start():
    """Noise-free, each window simulated from its logged start by the fit's model (its RK4 substeps, the
    actuators' lags from the log's start) follows the dive of the true file; the perturbed start's does not."""
    log = make_fin_dive(vehicles.load("remus100"), seconds=40.0, seed=1, current=CURRENT, sensor_noise=(0.0, 0.0))
    f32 = lambda x: jnp.asarray(x, jnp.float32)

    def rms(data: dict) -> np.ndarray:
        p = Parametrisation(data, ("current",))
        params, _ = p.vehicle(jnp.zeros(p.size))
        windows, _ = make_windows(log, 21, params)
        one = lambda *inputs: simulate_window(params, f32(CURRENT), *inputs, substeps=2)
        simulated = jax.jit(jax.vmap(one))(f32(windows.measured[:, 0]), f32(windows.start_propeller),
                                           f32(windows.commands), f32(windows.steps))
        return np.sqrt(np.mean(np.asarray(errors(simulated, f32(windows.measured))) ** 2, axis=(0, 1)))

    true, start = rms(vehicles.load("remus100")), rms(perturbed_start())
    assert np.all(true < 1e-4), true  # [m/s, rad/s, rad, m]: float32 and the fit's coarser substeps
    assert start[0] > 10 * true[0] and start[5] > 10 * true[5], (start, true)  # surge and yaw see the start


@pytest.fixture(scope="module")
def full_fit():
    log = make_fin_dive(vehicles.load("remus100"), seconds=120.0, seed=0, current=CURRENT)
    start = Parametrisation(perturbed_start(), GROUPS)
    truth = np.concatenate([Parametrisation(vehicles.load("remus100"), GROUPS[:-1]).starts, CURRENT])
    return fit(log, start, window=WINDOW), truth, start


@pytest.mark.slow
def test_the_fin_fit_recovers_the_lift_slopes_drag_and_damping(full_fit):
    result, truth, start = full_fit
    labels = [parameter.label for parameter in start.parameters]
    assert_recovered(start.parameters, result, truth, TOLERANCE, Z_LIMIT, current_tolerance=0.02)
    excited = {label for label, e in zip(labels, result.is_excited, strict=True) if e}
    assert {"fin_lift[rudder_lift_slope]", "fin_lift[stern_lift_slope]", "hull_drag[hull_drag_coefficient]",
            "hull_drag[crossflow_drag_coefficient]", "linear_damping[q]", "linear_damping[r]"} <= excited
    assert np.all(result.rmse_after[:6] < 1.35 * NOISE_RMS)  # near the noise, the floor no model can beat
    assert np.all(result.rmse_after[[0, 1, 2, 4, 5]] < result.rmse_before[[0, 1, 2, 4, 5]])  # u v w q r
    assert result.rmse_after[0] < 0.7 * result.rmse_before[0]  # surge: the drag the start got wrong
    assert result.rmse_after[3] < 1.05 * result.rmse_before[3]  # roll, which the fins do not drive: no worse
