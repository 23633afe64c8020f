"""The fit recovers a known vehicle from a synthetic noisy dive, and names what the dive does not excite.

The true vehicle is the BlueROV2 Heavy with its damping and added mass perturbed by up to +-30 %;
the fit starts from the shipped file. The dive: the documented excitation (auvjax.identification.
synthetic), the task's sensor noise (0.05 to 0.1 per channel, SI units) and a 0.1 m/s current.
Tolerance (docs/identification.md §3): every excited parameter within TOLERANCE of its true value and
within Z_LIMIT of its reported standard deviations (measured at this seed: 1.4 to 6.4 % off on
all but the weakly driven roll's quadratic damping, 11 %; |z| at most 2.0).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from auvjax import vehicles
from auvjax.identification.fit import WindowProblem, channels, deviations, fit, make_windows, noise_scale
from auvjax.identification.parameters import Parametrisation
from auvjax.identification.synthetic import make_dive
from tests.identification.recovery import assert_recovered

TOLERANCE = 0.15  # relative, on an excited parameter, for a 120 s dive
Z_LIMIT = 3.0  # the error in units of the fit's own standard deviation
NOISE_RMS = ((0.1**3 - 0.05**3) / (3 * 0.05)) ** 0.5  # the sensor noise's RMS: N(0, s^2), s ~ U[0.05, 0.1]
GROUPS = ("quadratic_damping", "added_mass", "current")
CURRENT = (0.1, -0.05, 0.0)


def perturbed_vehicle(seed: int) -> dict:
    data = vehicles.load("bluerov2_heavy")
    rng = np.random.default_rng(seed)
    data["quadratic_damping"]["value"] = [v * rng.uniform(0.7, 1.3) for v in data["quadratic_damping"]["value"]]
    added = np.asarray(data["added_mass"]["value"], np.float64)
    added[np.diag_indices(6)] *= rng.uniform(0.7, 1.3, 6)
    data["added_mass"]["value"] = added.tolist()
    return data


def true_values(data: dict) -> np.ndarray:
    return np.concatenate([Parametrisation(data, GROUPS[:2]).starts, CURRENT])


@pytest.fixture(scope="module")
def full_fit():
    truth = perturbed_vehicle(1)
    log = make_dive(truth, seconds=120.0, seed=0, current=CURRENT)
    start = Parametrisation(vehicles.load("bluerov2_heavy"), GROUPS)
    return fit(log, start), true_values(truth), start, log


@pytest.mark.slow
def test_the_fit_recovers_every_excited_parameter(full_fit):
    result, truth, start, _ = full_fit
    moved = np.abs(start.starts[:12] - truth[:12]) / truth[:12]
    assert moved.max() > 0.2  # the start is far from the truth
    assert_recovered(start.parameters, result, truth, TOLERANCE, Z_LIMIT, current_tolerance=0.01)
    assert result.is_excited[:12].sum() >= 10  # the dive drives every axis


@pytest.mark.slow
def test_the_fit_predicts_held_out_windows_better(full_fit):
    result, _, _, _ = full_fit
    assert np.all(result.rmse_after[:6] < result.rmse_before[:6])
    assert np.all(result.rmse_after[:6] < 1.35 * NOISE_RMS)  # near the noise, the floor no model can beat


@pytest.mark.slow
def test_a_dive_without_sway_and_yaw_flags_them():
    truth = perturbed_vehicle(2)
    log = make_dive(truth, seconds=90.0, seed=3, axes="uw")
    start = Parametrisation(vehicles.load("bluerov2_heavy"), ("quadratic_damping", "added_mass"))
    result = fit(log, start)
    flagged = {parameter.label for parameter, excited in zip(start.parameters, result.is_excited, strict=True)
               if not excited}
    assert {"quadratic_damping[v]", "quadratic_damping[r]"} <= flagged
    assert not {"quadratic_damping[u]", "quadratic_damping[w]", "added_mass[u]", "added_mass[w]"} & flagged


@pytest.mark.slow
def test_the_deviations_are_the_curvature_at_the_optimum(full_fit):
    """The solver's kept Jacobian and residuals are those at the optimum it returns: the same deviations as a
    Jacobian computed afresh there (forward mode through the windows' residuals)."""
    result, _, start, log = full_fit
    fitted, _ = make_windows(log, 21, start.base)
    problem = WindowProblem(start, fitted, noise_scale(channels(log)), substeps=2)  # 10 Hz: two 0.05 s substeps
    theta = jnp.asarray(result.theta, jnp.float32)
    jacobian = jax.jit(jax.jacfwd(problem.residuals))(theta)
    residual = np.asarray(problem.residuals(theta), np.float64)
    assert residual.size == result.num_residuals
    fresh = deviations(start, theta, jacobian, residual, fitted.measured.shape[0] * fitted.measured.shape[-1])
    np.testing.assert_allclose(result.std, fresh, rtol=2e-3)
