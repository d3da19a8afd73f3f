"""The committed URDF is the generated one, and PyBullet reads the same arm inertia as Pinocchio."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pybullet

from mm_description.dynamics import Model
from mm_description.params import PAPER
from mm_description.topics import ARM_JOINTS
from mm_description.urdf import committed_urdf_path, generate_urdf, load_committed_urdf


def test_committed_urdf_equals_generated() -> None:
    assert load_committed_urdf() == generate_urdf(PAPER), (
        f"{committed_urdf_path()} is stale: run `python -m mm_description.urdf`"
    )


def test_generation_is_deterministic_and_follows_the_parameters() -> None:
    assert generate_urdf(PAPER) == generate_urdf(PAPER)
    assert generate_urdf(PAPER.with_overrides(L2=0.25)) != generate_urdf(PAPER)


def test_pybullet_arm_mass_matrix_agrees_with_pinocchio() -> None:
    client = pybullet.connect(pybullet.DIRECT)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "mm.urdf"
            path.write_text(generate_urdf(PAPER))
            body = pybullet.loadURDF(str(path), useFixedBase=True, physicsClientId=client,
                                     flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
        names = [pybullet.getJointInfo(body, j, physicsClientId=client)[1].decode()
                 for j in range(pybullet.getNumJoints(body, physicsClientId=client))]
        movable = [j for j in range(len(names))
                   if pybullet.getJointInfo(body, j, physicsClientId=client)[2] != pybullet.JOINT_FIXED]
        model = Model(PAPER, armature=False)  # PyBullet has no armature
        rng = np.random.default_rng(3)
        for _ in range(5):
            q_r = rng.uniform(-1.5, 1.5, 3)
            positions = [0.0] * len(movable)
            for k, name in enumerate(ARM_JOINTS):
                positions[movable.index(names.index(name))] = float(q_r[k])
            M_pb = np.array(pybullet.calculateMassMatrix(body, positions, physicsClientId=client))
            rows = [movable.index(names.index(n)) for n in ARM_JOINTS]
            M22 = model.terms(np.concatenate([[0.0, 0.0, 0.0], q_r]), np.zeros(6)).M22
            np.testing.assert_allclose(M_pb[np.ix_(rows, rows)], M22, rtol=1e-6, atol=1e-9)
    finally:
        pybullet.disconnect(client)
