"""The analytic reduced model against closed forms, brute force and energy balance."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flexjoint_mj import dynamics
from flexjoint_mj.params import PAPER_PLANT, PlantParams

# A plant unlike the paper's on every field, with Km != Kb, so that no term can hide
# behind equal joints or equal constants.
ODD_PLANT = PlantParams(
    m=(1.3, 1.7), l=(0.9, 1.2), lc=(0.4, 0.55), I=(0.1, 0.3), b=(0.8, 1.3),
    c=(4.0, 6.0), R=(1.4, 1.9), L=(0.0012, 0.0009), Kb=(0.24, 0.3), Km=(0.28, 0.25),
    J=(0.00025, 0.00018), B=(0.0012, 0.0008), r=(0.025, 0.018), K=(450.0, 560.0),
    g=9.7, coulomb_eps=1e-2,
)
PLANTS = pytest.mark.parametrize("params", [PAPER_PLANT, ODD_PLANT], ids=["paper", "odd"])


def random_states(count, seed=0):
    rng = np.random.default_rng(seed)
    scale = np.array([1.5, 1.5, 60.0, 60.0, 2.0, 2.0, 80.0, 80.0, 10.0, 10.0])
    return rng.normal(size=(count, 10)) * scale


def test_state_names_are_the_contract_order():
    assert dynamics.STATE_NAMES == (
        "q1", "q2", "qm1", "qm2", "dq1", "dq2", "dqm1", "dqm2", "i1", "i2"
    )


@PLANTS
def test_rest_state_relaxes_the_springs(params):
    q = np.array([[0.3, -0.2], [1.0, 0.5], [-1.2, 2.0]])
    x = dynamics.rest_state(q, params)
    assert x.shape == (3, 10)
    assert np.array_equal(x[:, :2], q)
    assert np.array_equal(x[:, 4:], np.zeros((3, 6)))
    # r * (q / r) may differ from q by one rounding; K * 1 ulp of 2 rad is ~ 2e-13 N·m.
    np.testing.assert_allclose(dynamics.spring_torque(q, x[:, 2:4], params), 0.0, atol=1e-12)
    assert np.array_equal(dynamics.rest_state(), np.zeros(10))


def brute_force_kinetic_energy(q, dq, params):
    # Links as rigid bodies in the plane: centre-of-mass velocities and spins.
    (m1, m2), (l1, _), (lc1, lc2), (i1, i2) = params.m, params.l, params.lc, params.I
    q1, q2, dq1, dq2 = q[..., 0], q[..., 1], dq[..., 0], dq[..., 1]
    v1 = lc1 * dq1
    vx2 = -l1 * np.sin(q1) * dq1 - lc2 * np.sin(q1 + q2) * (dq1 + dq2)
    vz2 = l1 * np.cos(q1) * dq1 + lc2 * np.cos(q1 + q2) * (dq1 + dq2)
    return 0.5 * (m1 * v1**2 + i1 * dq1**2 + m2 * (vx2**2 + vz2**2) + i2 * (dq1 + dq2) ** 2)


def potential_from_heights(q, params):
    (m1, m2), (l1, _), (lc1, lc2) = params.m, params.l, params.lc
    z1 = lc1 * np.sin(q[..., 0])
    z2 = l1 * np.sin(q[..., 0]) + lc2 * np.sin(q[..., 0] + q[..., 1])
    return params.g * (m1 * z1 + m2 * z2)


@PLANTS
def test_mass_matrix_is_the_kinetic_energy_of_the_rigid_links(params):
    x = random_states(200)
    q, dq = x[:, :2], x[:, 4:6]
    mass = dynamics.mass_matrix(q, params)
    quadratic = 0.5 * np.einsum("ni,nij,nj->n", dq, mass, dq)
    # Same sums in another order: agreement to a few ulps of energies of order 10 J.
    np.testing.assert_allclose(quadratic, brute_force_kinetic_energy(q, dq, params), rtol=1e-12)
    assert np.array_equal(mass, np.swapaxes(mass, -1, -2))


@PLANTS
def test_coriolis_vector_from_the_christoffel_symbols(params):
    # C(q, dq) dq = dD/dt dq - 1/2 d/dq (dq^T D dq), with D's derivative by central
    # differences (D depends on q2 only).
    x = random_states(50, seed=1)
    q, dq = x[:, :2], x[:, 4:6]
    step = 1e-6
    shift = np.array([0.0, step])
    dmass = (dynamics.mass_matrix(q + shift, params) - dynamics.mass_matrix(q - shift, params)) / (
        2 * step
    )
    dmass_dt = dmass * dq[:, 1, None, None]
    expected = np.einsum("nij,nj->ni", dmass_dt, dq)
    expected[:, 1] -= 0.5 * np.einsum("ni,nij,nj->n", dq, dmass, dq)
    # Central differences err by ~step² * |D'''| ~ 1e-12 plus rounding 1e-16/step ~ 1e-10
    # relative to torques of order 10 N·m.
    np.testing.assert_allclose(
        dynamics.coriolis_vector(q, dq, params), expected, rtol=1e-7, atol=1e-7
    )


@PLANTS
def test_gravity_is_the_gradient_of_the_potential(params):
    q = random_states(50, seed=2)[:, :2]
    step = 1e-6
    gradient = np.stack(
        [
            (potential_from_heights(q + e, params) - potential_from_heights(q - e, params))
            / (2 * step)
            for e in (np.array([step, 0.0]), np.array([0.0, step]))
        ],
        axis=-1,
    )
    # Central differences: error ~ step² * |V'''| ~ 1e-11 and rounding ~ 1e-16 * 50 / step.
    np.testing.assert_allclose(dynamics.gravity_vector(q, params), gradient, atol=1e-7)


def test_gravity_points_down_when_level():
    # Level links (q = 0): gravity torques are the weights times their lever arms.
    g = dynamics.gravity_vector(np.zeros(2))
    (m1, m2), lc, l1 = PAPER_PLANT.m, PAPER_PLANT.lc, PAPER_PLANT.l[0]
    expected = [(m1 * lc[0] + m2 * (l1 + lc[1])) * 9.81, m2 * lc[1] * 9.81]
    np.testing.assert_allclose(g, expected, rtol=1e-15)  # same three products, rounding only


@pytest.mark.parametrize("eps", [1e-3, 1e-2])
def test_friction_smooth_law(eps):
    params = PAPER_PLANT.replace(coulomb_eps=eps, b=(0.7, 1.1), c=(5.0, 3.0))
    v = np.array([[eps, -2 * eps], [0.0, 0.0], [10.0, -10.0]])
    expected = np.array(
        [
            [0.7 * eps + 5.0 * math.tanh(1.0), -1.1 * 2 * eps - 3.0 * math.tanh(2.0)],
            [0.0, 0.0],
            [0.7 * 10 + 5.0 * math.tanh(10 / eps), -1.1 * 10 - 3.0 * math.tanh(10 / eps)],
        ]
    )
    np.testing.assert_allclose(dynamics.friction_torque(v, params), expected, rtol=1e-15)


def test_friction_exact_sign_when_eps_is_zero():
    params = PAPER_PLANT.replace(coulomb_eps=0.0)
    v = np.array([[1e-300, -1e-300], [0.0, -0.0], [3.0, -3.0]])
    expected = np.array([[5.0, -5.0], [0.0, 0.0], [3.0 + 5.0, -3.0 - 5.0]])
    # Exact: products of exact values (1e-300 * b underflows into the sum's rounding).
    assert np.array_equal(dynamics.friction_torque(v, params), expected)


@PLANTS
def test_batched_equals_scalar_exactly(params):
    x = random_states(150, seed=3)
    u = np.random.default_rng(4).uniform(-40, 40, size=(150, 2))
    batched = dynamics.state_derivative(x, u, params)
    looped = np.array([dynamics.state_derivative(x[n], u[n], params) for n in range(150)])
    assert batched.shape == (150, 10)
    assert np.array_equal(batched, looped)
    # Extra leading axes and broadcasting of one voltage over the batch.
    stacked = dynamics.state_derivative(x.reshape(3, 50, 10), u.reshape(3, 50, 2), params)
    assert np.array_equal(stacked.reshape(150, 10), batched)
    one_u = dynamics.state_derivative(x, u[7], params)
    assert np.array_equal(one_u, dynamics.state_derivative(x, np.tile(u[7], (150, 1)), params))
    steps = dynamics.rk4_step(x, u, 5e-4, params)
    assert np.array_equal(
        steps, np.array([dynamics.rk4_step(x[n], u[n], 5e-4, params) for n in range(150)])
    )


@PLANTS
def test_energy_functions_are_batched(params):
    x = random_states(20, seed=5)
    for function in (dynamics.kinetic_energy, dynamics.potential_energy,
                     dynamics.magnetic_energy, dynamics.total_energy):
        batched = function(x.reshape(4, 5, 10), params)
        assert batched.shape == (4, 5)
        assert np.array_equal(batched.reshape(20), [function(row, params) for row in x])


def equilibrium(q_star, params):
    """Closed-form rest point under constant voltage: state and voltage."""
    q_star = np.asarray(q_star, dtype=float)
    gravity = dynamics.gravity_vector(q_star, params)
    k, r = np.asarray(params.K), np.asarray(params.r)
    qm_star = (q_star + gravity / k) / r  # spring torque K*(r*qm - q) holds gravity
    i_star = r * gravity / np.asarray(params.Km)  # rotor: Km*i = r*(spring torque)
    u_star = np.asarray(params.R) * i_star  # no back-emf at rest
    x_star = np.concatenate([q_star, qm_star, np.zeros(4), i_star])
    return x_star, u_star


@PLANTS
@pytest.mark.parametrize("q_star", [(0.0, 0.0), (0.6, -0.4), (-1.0, 1.3)])
def test_static_equilibrium_has_zero_derivative(params, q_star):
    x_star, u_star = equilibrium(q_star, params)
    derivative = dynamics.state_derivative(x_star, u_star, params)
    # Accelerations are differences of torques ~ 40 N·m (link) and ~ 1 N·m over
    # J = 2e-4 (rotor); a few ulps of those give at most ~1e-10 rad/s²; currents:
    # u - R*i of ~ 5 V over L = 1e-3 H gives ~1e-12 A/s.
    np.testing.assert_allclose(derivative, 0.0, atol=1e-9)


def test_static_equilibrium_needs_the_closed_form_voltage():
    x_star, u_star = equilibrium((0.6, -0.4), PAPER_PLANT)
    derivative = dynamics.state_derivative(x_star, u_star + [0.1, 0.0], PAPER_PLANT)
    assert derivative[8] == pytest.approx(0.1 / PAPER_PLANT.L[0], rel=1e-9)


def smooth_voltage(t):
    return np.array(
        [4.3 + 12 * np.sin(2 * np.pi * 0.9 * t) + 5 * np.sin(2 * np.pi * 2.6 * t),
         1.2 + 16 * np.sin(2 * np.pi * 1.4 * t + 1.0)]
    )


@PLANTS
def test_energy_balance_along_a_trajectory(params):
    # Integrate the state together with the accumulated net power; the change of total
    # energy must equal it. A wrong inertia, Coriolis, gravity, spring, friction or
    # electrics term breaks the balance by orders of magnitude more than the tolerance.
    def augmented(t, y):
        u = smooth_voltage(t)
        return np.append(
            dynamics.state_derivative(y[:10], u, params), dynamics.power_balance(y[:10], u, params)
        )

    x0 = dynamics.rest_state((0.2, -0.3), params)
    solution = solve_ivp(augmented, (0.0, 0.6), np.append(x0, 0.0), method="DOP853",
                         rtol=1e-9, atol=1e-9)
    assert solution.success
    x_end, energy_in = solution.y[:10, -1], solution.y[10, -1]
    change = dynamics.total_energy(x_end, params) - dynamics.total_energy(x0, params)
    assert abs(change) > 5.0  # J: the trajectory really moves energy around
    assert np.ptp(solution.y[0]) > 0.1 and np.ptp(solution.y[1]) > 0.1  # rad of swing
    # Measured: the balance holds to ~4e-12 J of ~13 J at this solver tolerance; making
    # the Coriolis vector 1 % too large breaks it by 2.6e-4 J. 1e-9 J sits between.
    assert change == pytest.approx(energy_in, abs=1e-9)


def test_power_balance_terms():
    # At a state with only currents and rotor speeds, the balance is electrical.
    x = np.zeros(10)
    x[6:8] = [20.0, -10.0]
    x[8:10] = [2.0, 3.0]
    u = np.array([5.0, -4.0])
    p = ODD_PLANT
    expected = sum(
        u[j] * x[8 + j] - p.R[j] * x[8 + j] ** 2 - p.B[j] * x[6 + j] ** 2
        + (p.Km[j] - p.Kb[j]) * x[8 + j] * x[6 + j]
        for j in range(2)
    )
    assert dynamics.power_balance(x, u, p) == pytest.approx(expected, rel=1e-14)


def test_rk4_step_is_fourth_order():
    # Global error over 20 ms from a moving state, against a tight DOP853: halving the
    # step must divide it by about 2**4 = 16.
    params = PAPER_PLANT.replace(coulomb_eps=1e-2)
    x0 = dynamics.rest_state((0.3, 0.2), params)
    x0[4:10] = [0.5, -0.4, 30.0, -25.0, 3.0, -2.0]
    u = np.array([12.0, -6.0])
    reference = solve_ivp(lambda t, y: dynamics.state_derivative(y, u, params), (0, 0.02), x0,
                          method="DOP853", rtol=1e-13, atol=1e-13).y[:, -1]
    errors = []
    for dt in (2.5e-4, 1.25e-4):
        x = x0
        for _ in range(round(0.02 / dt)):
            x = dynamics.rk4_step(x, u, dt, params)
        errors.append(np.abs(x[:2] - reference[:2]).max())
    # 16 up to higher-order terms; 11..21 brackets 2**4 and excludes orders 3 and 5.
    assert 11.0 < errors[0] / errors[1] < 21.0


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: dynamics.state_derivative(np.zeros(9), np.zeros(2)), "state x"),
        (lambda: dynamics.state_derivative(np.zeros(10), np.zeros(3)), "voltage u"),
        (lambda: dynamics.state_derivative(np.zeros((4, 10)), np.zeros((3, 2))), "broadcast"),
        (lambda: dynamics.state_derivative(np.zeros(10), np.zeros(2), {"m": 1}), "PlantParams"),
        (lambda: dynamics.mass_matrix(np.zeros(3)), "q has shape"),
        (lambda: dynamics.rest_state((1.0, 2.0, 3.0)), "q has shape"),
        (lambda: dynamics.rk4_step(np.zeros(10), np.zeros(2), 0.0), "step length"),
        (lambda: dynamics.rk4_step(np.zeros(10), np.zeros(2), math.nan), "step length"),
        (lambda: dynamics.total_energy(np.zeros(11)), "state x"),
    ],
)
def test_bad_input_raises_value_error(call, message):
    with pytest.raises(ValueError, match=message):
        call()


@pytest.mark.parametrize("field", ["m", "I", "R", "L", "K", "r", "J"])
def test_bad_parameters_raise_value_error(field):
    with pytest.raises(ValueError, match=field):
        PAPER_PLANT.replace(**{field: (1.0, -1.0)})
