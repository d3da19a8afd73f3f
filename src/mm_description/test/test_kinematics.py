"""Forward kinematics, the whole-body Jacobian and the closed-form IK of the 3R arm."""

from __future__ import annotations

import numpy as np
import pytest

from mm_description import kinematics as kin
from mm_description.dynamics import Model
from mm_description.errors import MmError, UnreachableError
from mm_description.params import PAPER

RNG = np.random.default_rng(7)


def _random_q(n: int) -> list[np.ndarray]:
    out = []
    for _ in range(n):
        q = np.concatenate([RNG.uniform(-2, 2, 2), RNG.uniform(-np.pi, np.pi, 1),
                            [RNG.uniform(-3, 3), RNG.uniform(-1.2, 2.0), RNG.uniform(0.05, 2.4)]])
        out.append(q)
    return out


def test_analytic_fk_matches_pinocchio_frame_placement() -> None:
    model = Model(PAPER)
    for q in _random_q(20):
        np.testing.assert_allclose(kin.end_effector(q, PAPER), model.end_effector_pin(q), atol=1e-12)


def test_jacobian_matches_finite_differences() -> None:
    h = 1e-7
    for q in _random_q(20):
        J = kin.end_effector_jacobian(q, PAPER)
        J_fd = np.column_stack([
            (kin.end_effector(q + h * e, PAPER) - kin.end_effector(q - h * e, PAPER)) / (2 * h) for e in np.eye(6)
        ])
        np.testing.assert_allclose(J, J_fd, atol=1e-7)


@pytest.mark.parametrize("elbow", list(kin.Elbow))
def test_ik_inverts_fk(elbow: kin.Elbow) -> None:
    for q in _random_q(30):
        q_r = q[3:].copy()
        q_r[2] = abs(q_r[2]) * elbow.value
        q_r[0] = (q_r[0] + np.pi) % (2 * np.pi) - np.pi
        if np.cos(q_r[1]) * PAPER.L2 + np.cos(q_r[1] + q_r[2]) * PAPER.L3 <= 1e-3:
            continue  # the wrist behind the vertical through joint 1: q1 flips by pi
        q_back = kin.arm_ik(kin.arm_point(q_r, PAPER), PAPER, elbow=elbow)
        np.testing.assert_allclose(q_back, q_r, atol=1e-9)


def test_closed_form_arm_jacobian_solve_matches_a_linear_solve() -> None:
    """J_r^-1 v in closed form equals numpy's LU solve of the arm block of the Jacobian (away from
    the singularities rho = 0 and sin q3 = 0)."""
    for q in _random_q(50):
        q_r = q[3:]
        J_r = kin.end_effector_jacobian(np.concatenate([np.zeros(3), q_r]), PAPER)[:, 3:]
        if abs(np.sin(q_r[2])) < 0.05 or abs(PAPER.L2 * np.cos(q_r[1]) + PAPER.L3 * np.cos(q_r[1] + q_r[2])) < 0.01:
            continue
        v = RNG.normal(0.0, 1.0, 3)
        x = kin.arm_jacobian_solve(q_r, v, PAPER)
        np.testing.assert_allclose(J_r @ np.array(x), v, atol=1e-12)
        np.testing.assert_allclose(x, np.linalg.solve(J_r, v), rtol=1e-10, atol=1e-12)


def test_ik_of_a_world_target_uses_the_platform_pose() -> None:
    q = np.array([1.0, 0.5, 0.7, 0.4, 0.6, 0.5])
    p_world = kin.end_effector(q, PAPER)
    q_r = kin.arm_ik(kin.world_to_base(p_world, q[:3]), PAPER)
    np.testing.assert_allclose(q_r, q[3:], atol=1e-12)


def test_unreachable_target_names_target_and_reach() -> None:
    far = np.array([1.0, 0.0, 0.3])
    with pytest.raises(UnreachableError) as info:
        kin.arm_ik(far, PAPER)
    assert isinstance(info.value, MmError) and isinstance(info.value, ValueError)
    assert info.value.reach == pytest.approx((0.08, 0.32))
    assert "1.0" in str(info.value) and "0.3200" in str(info.value)


def test_platform_kinematics_eq14_and_wheel_map_roundtrip() -> None:
    for d in (0.0, 0.07):
        p = PAPER.with_overrides(d=d)
        V = np.array([0.3, -0.8])
        q_v_dot = kin.S(0.4, d) @ V
        np.testing.assert_allclose(kin.S_pinv(0.4, d) @ q_v_dot, V, atol=1e-15)
        rates = kin.wheel_map(p.r, p.L) @ V
        np.testing.assert_allclose(kin.platform_velocity(rates, p), V, atol=1e-15)
    # straight driving spins both wheels equally, turning in place oppositely
    np.testing.assert_allclose(kin.wheel_map(0.05, 0.135) @ [0.1, 0.0], [2.0, 2.0])
    r_, l_ = kin.wheel_map(0.05, 0.135) @ [0.0, 1.0]
    assert r_ == pytest.approx(-l_) and r_ > 0


def test_S_dot_is_the_time_derivative_of_S() -> None:
    h, phi, w = 1e-7, 0.9, 1.3
    for d in (0.0, 0.2):
        fd = (kin.S(phi + h * w, d) - kin.S(phi - h * w, d)) / (2 * h)
        np.testing.assert_allclose(kin.S_dot(phi, w, d), fd, atol=1e-8)
