"""The JAX control step agrees with the independent NumPy one of tests/oracles/numpy_reference.py."""

import jax
import jax.numpy as jnp
import numpy as np
from oracles import numpy_reference  # tests/oracles/: tests/ is on the tests' path (pyproject.toml)

from auvjax.dynamics import vehicle
from auvjax.vehicles import load_vehicle


def test_numpy_reference__matches_the_jax_step_over_50_steps():
    params = load_vehicle("rexrov2").physics
    reference = numpy_reference.NumpyVehicle(params)
    t = np.arange(50) * 0.1
    commands = np.stack([200.0 * np.sin(0.4 * t + i) for i in range(6)], 1)
    current = np.array([0.5, -0.2, 0.1])
    eta0, nu0, prop0 = np.array([1.0, -2.0, -20.0, 0.05, -0.03, 0.4]), np.array([0.2, 0.1, 0, 0, 0, 0.05]), np.zeros(6)

    def body(state, command):
        state = vehicle.step_vehicle(params, state, command, jnp.asarray(current, jnp.float32), 0.1, 1, "rk4")
        return state, jnp.concatenate([jnp.stack(state.eta), jnp.stack(state.nu), jnp.stack(state.propeller_speed)])

    state0 = vehicle.VehicleState.from_arrays(eta0, nu0, prop0)
    _, jax_path = jax.jit(lambda s: jax.lax.scan(body, s, jnp.asarray(commands, jnp.float32)))(state0)

    eta, nu, prop = eta0, nu0, prop0
    numpy_path = []
    for command in commands:
        eta, nu, prop = reference.step(eta, nu, prop, command, current)
        numpy_path.append(np.concatenate([eta, nu, prop]))
    numpy_path = np.array(numpy_path)

    assert np.abs(numpy_path[-1, :6] - numpy_path[0, :6]).max() > 0.1  # the vehicle really moves
    np.testing.assert_allclose(np.asarray(jax_path)[:, :12], numpy_path[:, :12], atol=1e-4, rtol=1e-4)
    np.testing.assert_allclose(np.asarray(jax_path)[:, 12:], numpy_path[:, 12:], rtol=1e-5, atol=1e-3)
