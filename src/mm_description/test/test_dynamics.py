"""The paper's model properties (P1-P3, eq. 7, 10-13, the identity used in eq. 44) on the Pinocchio model."""

from __future__ import annotations

import numpy as np
import pytest

from mm_description import kinematics as kin
from mm_description.dynamics import Model
from mm_description.params import PAPER

RNG = np.random.default_rng(20190225)
STATES = [(RNG.uniform(-3, 3, 6), RNG.normal(0, 1.5, 6)) for _ in range(12)]


@pytest.fixture(scope="module", params=["armature", "bare", "offset"])
def model(request: pytest.FixtureRequest) -> Model:
    """The paper's robot with and without actuator inertia, and one whose C lies 5 cm ahead of the axle."""
    if request.param == "offset":
        return Model(PAPER.with_overrides(d=0.05))
    return Model(PAPER, armature=request.param == "armature")


def _M_dot(model: Model, q: np.ndarray, q_dot: np.ndarray, h: float = 1e-6) -> np.ndarray:
    return (model.terms(q + h * q_dot, q_dot).M - model.terms(q - h * q_dot, q_dot).M) / (2 * h)


def test_P1_mass_matrix_is_symmetric_positive_definite(model: Model) -> None:
    for q, q_dot in STATES:
        M = model.terms(q, q_dot).M
        np.testing.assert_allclose(M, M.T, atol=1e-14)
        assert np.linalg.eigvalsh(M).min() > 1e-4


def test_P2_M_dot_minus_2C_is_skew_symmetric(model: Model) -> None:
    for q, q_dot in STATES:
        t = model.terms(q, q_dot)
        N = _M_dot(model, q, q_dot) - 2.0 * t.C
        scale = np.abs(_M_dot(model, q, q_dot)).max() + np.abs(t.C).max()
        np.testing.assert_allclose(N + N.T, 0.0, atol=1e-7 * scale)


def test_P3_platform_block_and_reduced_model_are_skew(model: Model) -> None:
    for q, q_dot in STATES:
        # Reduced velocities only make sense on the constraint manifold: q_v_dot = S V.
        V = q_dot[:2]
        q_dot = np.concatenate([kin.S(q[2], model.params.d) @ V, q_dot[3:]])
        t = model.terms(q, q_dot)
        M_dot = _M_dot(model, q, q_dot)
        N11 = M_dot[:3, :3] - 2.0 * t.C11
        np.testing.assert_allclose(N11 + N11.T, 0.0, atol=1e-8)  # eq. 12
        h = 1e-6
        bar = lambda s: model.terms(q + s * q_dot, q_dot).M11_bar  # noqa: E731
        M11_bar_dot = (bar(h) - bar(-h)) / (2 * h)
        N_bar = M11_bar_dot - 2.0 * t.C11_bar
        np.testing.assert_allclose(N_bar + N_bar.T, 0.0, atol=1e-8)  # eq. 13


def test_eq44_identity_M21_dot_minus_C21_minus_C12T_vanishes(model: Model) -> None:
    for q, q_dot in STATES:
        t = model.terms(q, q_dot)
        M21_dot = _M_dot(model, q, q_dot)[3:, :3]
        np.testing.assert_allclose(M21_dot - t.C21 - t.C12.T, 0.0, atol=1e-8)


@pytest.mark.parametrize("d", [0.0, 0.05, -0.1, 0.3])
def test_S_spans_the_null_space_of_A_v(d: float) -> None:
    for phi in np.linspace(-np.pi, np.pi, 13):
        np.testing.assert_allclose(kin.S(phi, d).T @ kin.A_v(phi, d).T, 0.0, atol=1e-15)  # eq. 7
        assert np.linalg.matrix_rank(kin.S(phi, d)) == 2


def test_C_q_dot_is_rnea_nonlinear_effects_minus_gravity(model: Model) -> None:
    for q, q_dot in STATES:
        t = model.terms(q, q_dot)
        zero = np.zeros(6)
        nle = model.inverse_dynamics(q, q_dot, zero)
        np.testing.assert_allclose(t.C @ q_dot, nle - t.G, atol=1e-12)
        q_ddot = RNG.normal(size=6)
        np.testing.assert_allclose(t.M @ q_ddot + t.C @ q_dot + t.G, model.inverse_dynamics(q, q_dot, q_ddot),
                                   atol=1e-12)


def test_gravity_only_loads_the_arm(model: Model) -> None:
    q, q_dot = STATES[0]
    t = model.terms(q, q_dot)
    np.testing.assert_allclose(t.G1, 0.0, atol=1e-12)
    # Horizontal links 2 and 3: their weight about joint 2.
    flat = np.array([0, 0, 0.3, 0.0, 0.0, 0.0])
    G2 = model.terms(flat, np.zeros(6)).G2
    p = PAPER
    expect_q3 = p.m3 * 9.81 * p.L3 / 2
    expect_q2 = p.m2 * 9.81 * p.L2 / 2 + p.m3 * 9.81 * (p.L2 + p.L3 / 2)
    np.testing.assert_allclose(G2, [0.0, expect_q2, expect_q3], rtol=1e-3)


@pytest.mark.parametrize("d", [0.0, 0.05])
def test_input_matrix_reduces_to_the_wheel_map(d: float) -> None:
    p = PAPER.with_overrides(d=d)
    for phi in (0.0, 0.7, -2.0):
        np.testing.assert_allclose(kin.S(phi, d).T @ kin.B_v(phi, p), kin.wheel_map(p.r, p.L).T, atol=1e-14)
    # d = 0: the paper's B_v.
    B = kin.B_v(0.4, PAPER)
    c, s, r, L = np.cos(0.4), np.sin(0.4), PAPER.r, PAPER.L
    np.testing.assert_allclose(B, np.array([[c, c], [s, s], [L, -L]]) / r, atol=1e-14)


def test_armature_adds_reflected_inertia_to_the_arm_diagonal() -> None:
    q, q_dot = STATES[1]
    with_ = Model(PAPER, armature=True).terms(q, q_dot).M22
    bare = Model(PAPER, armature=False).terms(q, q_dot).M22
    np.testing.assert_allclose(with_ - bare, PAPER.servo_armature * np.eye(3), atol=1e-15)
    # and the wheels' armature shows in the reduced platform inertia as E^T J E
    E = kin.wheel_map(PAPER.r, PAPER.L)
    Mbar = Model(PAPER, armature=True).terms(q, q_dot).M11_bar - Model(PAPER, armature=False).terms(q, q_dot).M11_bar
    np.testing.assert_allclose(Mbar, PAPER.wheel_armature * E.T @ E, atol=1e-12)


def _rk4(model: Model, q: np.ndarray, nu: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    zero2, zero3 = np.zeros(2), np.zeros(3)

    def f(q: np.ndarray, nu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return model.q_dot(q, nu), model.forward_dynamics(q, nu, zero2, zero3)

    k1 = f(q, nu)
    k2 = f(q + dt / 2 * k1[0], nu + dt / 2 * k1[1])
    k3 = f(q + dt / 2 * k2[0], nu + dt / 2 * k2[1])
    k4 = f(q + dt * k3[0], nu + dt * k3[1])
    return (q + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]),
            nu + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]))


@pytest.mark.parametrize("d", [0.0, 0.05])
def test_constrained_forward_dynamics_conserves_energy_without_torque(d: float) -> None:
    model = Model(PAPER.with_overrides(d=d))
    q = np.array([0.1, -0.2, 0.3, 0.5, 0.8, 0.6])
    nu = np.array([0.4, 1.5, 2.0, -1.0, 3.0])
    e0 = model.energy(q, model.q_dot(q, nu))
    for _ in range(400):
        q, nu = _rk4(model, q, nu, 5e-4)
    e1 = model.energy(q, model.q_dot(q, nu))
    assert abs(e1 - e0) < 1e-6 * abs(e0)
    # and the motion is not trivial: the arm swung and the platform moved
    assert np.abs(q[3:] - np.array([0.5, 0.8, 0.6])).max() > 0.1
    # the nonholonomic constraint holds along the way
    assert abs((kin.A_v(q[2], d) @ model.q_dot(q, nu)[:3]).item()) < 1e-12


def test_forward_dynamics_inverts_inverse_dynamics() -> None:
    model = Model(PAPER)
    q = np.array([0.0, 0.0, 0.2, 0.3, 0.9, 0.4])
    nu = np.array([0.3, -0.2, 0.5, 0.1, -0.4])
    tau_v, tau_r = np.array([0.2, -0.1]), np.array([0.05, 1.0, 0.2])
    nu_dot = model.forward_dynamics(q, nu, tau_v, tau_r)
    q_dot = model.q_dot(q, nu)
    S, S_dot = kin.S(q[2], 0.0), kin.S_dot(q[2], q_dot[2], 0.0)
    q_ddot = np.concatenate([S @ nu_dot[:2] + S_dot @ nu[:2], nu_dot[2:]])
    t = model.terms(q, q_dot)
    residual = t.M @ q_ddot + t.C @ q_dot + t.G - np.concatenate([t.B_v @ tau_v, tau_r])
    # what is left is a pure constraint force A^T lambda
    np.testing.assert_allclose(residual[3:], 0.0, atol=1e-12)
    np.testing.assert_allclose(S.T @ residual[:3], 0.0, atol=1e-12)


def _S_f(phi: float, phi_dot: float, d: float) -> tuple[np.ndarray, np.ndarray]:
    """S_f = blockdiag(S, I3) and its time derivative (6x5 each)."""
    S_f, S_f_dot = np.zeros((6, 5)), np.zeros((6, 5))
    S_f[:3, :2], S_f[3:, 2:] = kin.S(phi, d), np.eye(3)
    S_f_dot[:3, :2] = kin.S_dot(phi, phi_dot, d)
    return S_f, S_f_dot


def test_pinocchio_velocity_map_Q_is_P_S_f_for_every_heading(model: Model) -> None:
    for phi in np.linspace(-np.pi, np.pi, 9):
        P, _ = model.projection_at(phi, 0.7)
        np.testing.assert_allclose(P @ _S_f(phi, 0.7, model.params.d)[0], model.Q, atol=1e-14)


def test_projections_at_many_headings_are_each_heading_s_projection_bit_for_bit(model: Model) -> None:
    phi = np.linspace(-4.0, 4.0, 37)
    P = model.projections_at(phi)
    assert P.shape == (len(phi), *model.projection_at(0.0, 0.0)[0].shape)
    for k, heading in enumerate(phi):
        np.testing.assert_array_equal(P[k], model.projection_at(float(heading), 0.0)[0])


def test_reduced_model_is_S_f_T_M_S_f_and_its_Coriolis_and_gravity(model: Model) -> None:
    for q, q_dot in STATES:
        nu = q_dot[1:]  # any admissible velocities
        S_f, S_f_dot = _S_f(q[2], nu[1], model.params.d)
        t = model.terms(q, S_f @ nu)
        scale = np.abs(t.M).max() + np.abs(t.C).max() * (1.0 + np.abs(S_f_dot).max())
        np.testing.assert_allclose(t.M_bar, S_f.T @ t.M @ S_f, atol=1e-14 * scale)
        np.testing.assert_allclose(t.C_bar, S_f.T @ (t.M @ S_f_dot + t.C @ S_f), atol=1e-13 * scale)
        np.testing.assert_allclose(t.G_bar, S_f.T @ t.G, atol=1e-14 * np.abs(t.G).max())
        # the paper's blocks: M11_bar, C11_bar of eq. 10 and the arm's M22, C22, G2
        np.testing.assert_allclose(t.M11_bar, t.S.T @ t.M11 @ t.S, atol=1e-14 * scale)
        np.testing.assert_allclose(t.C11_bar, t.S.T @ (t.M11 @ t.S_dot + t.C11 @ t.S), atol=1e-13 * scale)
        np.testing.assert_allclose(t.M22, t.M[3:, 3:], atol=1e-15 * scale)
        np.testing.assert_allclose(t.C22, t.C[3:, 3:], atol=1e-15 * scale)
        np.testing.assert_allclose(t.G2, t.G[3:], atol=1e-15 * np.abs(t.G).max())


def test_terms_from_admissible_velocities_are_the_terms_at_S_f_nu(model: Model) -> None:
    for q, q_dot in STATES:
        nu = q_dot[1:]
        a, b = model.terms_nu(q, nu), model.terms(q, model.q_dot(q, nu))
        for name in ("M_bar", "C_bar", "G_bar", "M", "C", "G", "S", "S_dot", "B_v", "A_v"):
            x, y = getattr(a, name), getattr(b, name)
            np.testing.assert_allclose(x, y, atol=1e-13 * (1.0 + np.abs(y).max()), err_msg=name)


def test_a_payload_is_a_point_mass_at_the_end_effector() -> None:
    """G2 gains the payload's weight times its lever arm (the Jacobian of the end effector's height), and
    M22 its mass times J_r^T J_r up to the payload sphere's own small inertia."""
    m_p = 0.3
    base, loaded = Model(PAPER), Model(PAPER.with_overrides(payload_mass=m_p))
    for q_r in ([0.3, 0.6, -0.4], [1.2, -0.2, 0.9]):
        q = np.array([0.1, -0.2, 0.4, *q_r])
        J = kin.end_effector_jacobian(q, PAPER)[:, 3:]
        dG = loaded.terms(q, np.zeros(6)).G2 - base.terms(q, np.zeros(6)).G2
        np.testing.assert_allclose(dG, m_p * 9.81 * J[2], rtol=1e-3, atol=1e-9)
        dM = loaded.terms(q, np.zeros(6)).M22 - base.terms(q, np.zeros(6)).M22
        np.testing.assert_allclose(dM, m_p * J.T @ J, atol=0.4 * m_p * 0.02**2 * 3)
