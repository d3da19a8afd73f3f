"""The closed-form reduced model over a batch equals Pinocchio's (Model) on random states and robots."""

from __future__ import annotations

import numpy as np
import pytest

from mm_description import closed_form
from mm_description.batch_dynamics import BatchModel
from mm_description.dynamics import Model
from mm_description.params import PAPER

RNG = np.random.default_rng(20261221)
#: Robots of one batch: the paper's, without armature, with a payload and heavier links, C ahead of the axle.
ROBOTS = [Model(PAPER), Model(PAPER, armature=False),
          Model(PAPER.with_overrides(payload_mass=0.35, m2=0.65, servo_armature=2.0 * PAPER.servo_armature)),
          Model(PAPER.with_overrides(d=0.05, r=0.06, L=0.15))]


@pytest.fixture(scope="module")
def batch() -> BatchModel:
    return BatchModel(ROBOTS)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


def test_reduced_terms_equal_pinocchio(batch: BatchModel) -> None:
    for _ in range(10):
        q = RNG.uniform(-3.0, 3.0, (len(ROBOTS), 6))
        nu = RNG.normal(0.0, 1.5, (len(ROBOTS), 5))
        M_C_bar, G_bar = batch.terms(q[:, 3:], nu)
        for i, model in enumerate(ROBOTS):
            t = model.terms_nu(q[i], nu[i])
            assert _rel(M_C_bar[i, :, :5], t.M_bar) < 1e-12
            assert np.abs(M_C_bar[i, :, 5:] - t.C_bar).max() < 1e-12 * np.abs(t.M_C_bar).max()
            assert _rel(G_bar[i], t.G_bar) < 1e-12


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "numpy"])
def test_the_bias_is_pinocchios_c_bar_nu_plus_g_bar(batch: BatchModel, compiled: bool,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    """h_bar = C_bar nu + G_bar, by the compiled right-hand side and by the closed form in numpy alike."""
    if not compiled:
        import mm_description.batch_dynamics as bd

        monkeypatch.setattr(bd, "mass_and_rhs", lambda *args: None)
    for _ in range(5):
        q = RNG.uniform(-3.0, 3.0, (len(ROBOTS), 6))
        nu = RNG.normal(0.0, 1.5, (len(ROBOTS), 5))
        h = batch.bias(q[:, 3:], nu)
        for i, model in enumerate(ROBOTS):
            t = model.terms_nu(q[i], nu[i])
            assert _rel(h[i], t.C_bar @ nu[i] + t.G_bar) < 1e-12


def test_forward_dynamics_equal_the_six_coordinate_model(batch: BatchModel) -> None:
    for _ in range(5):
        q = RNG.uniform(-3.0, 3.0, (len(ROBOTS), 6))
        nu = RNG.normal(0.0, 1.5, (len(ROBOTS), 5))
        tau = RNG.normal(0.0, 1.0, (len(ROBOTS), 5))
        nu_dot = batch.forward_dynamics(q[:, 3:], nu, tau)
        for i, model in enumerate(ROBOTS):
            assert _rel(nu_dot[i], model.forward_dynamics(q[i], nu[i], tau[i, :2], tau[i, 2:])) < 1e-12


def test_a_batch_of_one_is_its_sample(batch: BatchModel) -> None:
    q_r, nu = RNG.uniform(-3.0, 3.0, (len(ROBOTS), 3)), RNG.normal(0.0, 1.0, (len(ROBOTS), 5))
    M_C_bar, G_bar = batch.terms(q_r, nu)
    one = BatchModel(ROBOTS[2:3]).terms(q_r[2:3], nu[2:3])
    np.testing.assert_allclose(one[0][0], M_C_bar[2], rtol=1e-14, atol=1e-14 * np.abs(M_C_bar[2]).max())
    np.testing.assert_allclose(one[1][0], G_bar[2], rtol=1e-14, atol=1e-14 * np.abs(G_bar[2]).max())


def test_a_parameter_the_closed_form_fixes_at_zero_is_refused() -> None:
    model = Model(PAPER)
    model.pin_model.inertias[2].lever = np.array([0.0, 0.01, 0.08])  # an off-axis centre of mass of link 1
    with pytest.raises(ValueError, match=r"b1\.c1"):
        BatchModel([model])


def test_the_committed_module_is_what_the_generator_writes() -> None:
    pytest.importorskip("sympy", reason="the generator needs sympy (mm_description's pip extra)")
    from mm_description.closed_form_gen import OUT, reproducible_text

    assert OUT.read_text(encoding="utf-8") == reproducible_text(), "run python -m mm_description.closed_form_gen"
    assert closed_form.FREE
