"""The Reference bloc: shipped families, exact derivatives, the IK policy, and file validation."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from mm_description import kinematics as kin
from mm_description.errors import ConfigError
from mm_description.params import PAPER

from mm_control.reference import Reference, wrap_angle
from mm_control.trajectory import Trajectory
from mm_control.trajectory_file import available_trajectories, load_trajectory, trajectories_dir

H = 1e-4  # finite-difference step [s]


def _fd(f, t: float, h: float = H):  # noqa: ANN001, ANN202 - small numeric helper
    return (np.asarray(f(t + h)) - np.asarray(f(t - h))) / (2 * h)


def _platform_vector(traj: Trajectory, t: float) -> np.ndarray:
    p = traj.reference(t).platform
    return np.array([p.x_r, p.y_r, p.phi_r, p.v_r, p.w_r])


@pytest.fixture(scope="module", params=["paper", "line", "circle", "lemniscate"])
def family(request: pytest.FixtureRequest) -> Trajectory:
    return load_trajectory(request.param)


def test_the_four_families_ship_as_data() -> None:
    assert set(available_trajectories()) >= {"paper", "line", "circle", "lemniscate"}


def test_platform_reference_is_a_unicycle_trajectory_with_exact_derivatives(family: Trajectory) -> None:
    for t in np.linspace(0.3, family.duration - 0.3, 7):
        ref = family.reference(t).platform
        d_num = _fd(lambda s: _platform_vector(family, s), t)
        d_num[2] = wrap_angle(d_num[2] * 2 * H) / (2 * H)  # phi_r may wrap at +-pi
        # eq. 14 for the reference: q_v_r_dot = S(phi_r) V_ref
        np.testing.assert_allclose(d_num[:3], kin.S(ref.phi_r, PAPER.d) @ ref.V_ref, atol=1e-7)
        np.testing.assert_allclose(d_num[3:], ref.V_ref_dot, atol=1e-7)


def test_platform_reference_satisfies_eq14_for_an_offset_axle(tmp_path: Path) -> None:
    params = PAPER.with_overrides(d=0.05)
    traj = load_trajectory("circle", params=params)
    for t in (1.0, 17.0, 44.0):
        ref = traj.reference(t).platform
        d_num = _fd(lambda s: _platform_vector(traj, s), t)
        np.testing.assert_allclose(d_num[:3], kin.S(ref.phi_r, 0.05) @ ref.V_ref, atol=1e-7)


def test_arm_reference_puts_the_end_effector_on_its_target(family: Trajectory) -> None:
    for t in np.linspace(0.0, family.duration, 9):
        ref = family.reference(t)
        q = np.concatenate([ref.platform.q_v_r, ref.arm.q_r_des])
        np.testing.assert_allclose(kin.end_effector(q, PAPER), ref.p_des, atol=1e-12)


def test_arm_reference_derivatives_match_finite_differences(family: Trajectory) -> None:
    for t in np.linspace(0.5, family.duration - 0.5, 6):
        ref = family.reference(t)
        np.testing.assert_allclose(_fd(lambda s: family.reference(s).arm.q_r_des, t), ref.arm.q_r_des_dot,
                                   atol=1e-7)
        np.testing.assert_allclose(_fd(lambda s: family.reference(s).arm.q_r_des_dot, t), ref.arm.q_r_des_ddot,
                                   atol=1e-6)
        np.testing.assert_allclose(_fd(lambda s: family.reference(s).p_des, t), ref.p_des_dot, atol=1e-8)
        np.testing.assert_allclose(_fd(lambda s: family.reference(s).p_des_dot, t), ref.p_des_ddot, atol=1e-7)


def test_whole_body_velocity_of_the_reference_moves_the_end_effector_as_p_des_dot(family: Trajectory) -> None:
    """The Jacobian route: J(q_ref) [S V_ref; q_r_des_dot] = p_des_dot (the platform's contribution included)."""
    for t in np.linspace(0.2, family.duration - 0.2, 5):
        ref: Reference = family.reference(t)
        q = np.concatenate([ref.platform.q_v_r, ref.arm.q_r_des])
        q_dot = np.concatenate([kin.S(ref.platform.phi_r, PAPER.d) @ ref.platform.V_ref, ref.arm.q_r_des_dot])
        np.testing.assert_allclose(kin.end_effector_jacobian(q, PAPER) @ q_dot, ref.p_des_dot, atol=1e-12)


def test_paper_trajectory_ranges_match_figures_5_to_10() -> None:
    traj = load_trajectory("paper")
    refs = traj.sample(0.05)
    P = np.array([r.platform.q_v_r for r in refs])
    q = np.degrees(np.array([r.arm.q_r_des for r in refs]))
    assert traj.duration == 40.0
    assert P[0, 0] == pytest.approx(0.0, abs=1e-12) and P[-1, 0] == pytest.approx(3.0, abs=0.05)  # Fig. 7a
    assert 0.2 <= P[:, 1].max() <= 0.3 and P[:, 1].min() >= -1e-9  # Fig. 7b: y to about 0.25 m
    assert 0.05 <= np.abs(P[:, 2]).max() <= 0.2  # Fig. 7c: small heading
    assert np.all(np.array([r.platform.v_r for r in refs]) > 0.0)
    # Fig. 9: q1 30-60 deg, q2 0-100 deg, q3 20-80 deg, each range mostly covered
    assert q[:, 0].min() >= 29.9 and q[:, 0].max() <= 60.1 and np.ptp(q[:, 0]) >= 29.0
    assert q[:, 1].min() >= 0.0 and q[:, 1].max() <= 100.0 and np.ptp(q[:, 1]) >= 60.0
    assert q[:, 2].min() >= 20.0 and q[:, 2].max() <= 80.0 and np.ptp(q[:, 2]) >= 50.0


def test_paper_run_starts_off_the_arm_reference() -> None:
    traj = load_trajectory("paper")
    q0, nu0 = traj.initial_state()
    ref = traj.reference(0.0)
    np.testing.assert_allclose(ref.arm.q_r_des - q0[3:], [-0.14, -0.14, -0.26])
    np.testing.assert_allclose(q0[:3], ref.platform.q_v_r)
    np.testing.assert_array_equal(nu0, np.zeros(5))


# --------------------------------------------------------------------------------- validation


def _paper_doc() -> dict:
    return yaml.safe_load((trajectories_dir() / "paper.yaml").read_text(encoding="utf-8"))


def _write(tmp_path: Path, doc: dict, name: str = "t.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(doc), encoding="utf-8")
    return p


def test_a_copy_of_the_paper_file_loads(tmp_path: Path) -> None:
    traj = load_trajectory(_write(tmp_path, _paper_doc()))
    np.testing.assert_allclose(traj.reference(12.3).arm.q_r_des, load_trajectory("paper").reference(12.3).arm.q_r_des)


def test_platform_path_that_is_only_C2_is_refused(tmp_path: Path) -> None:
    doc = _paper_doc()
    doc["platform"]["y"] = [{"step": {"t0": 0.0, "t1": 40.0, "delta": 0.25, "order": 5}}]
    with pytest.raises(ConfigError) as info:
        load_trajectory(_write(tmp_path, doc))
    assert info.value.field == "platform.y[0].step.order" and info.value.value == 5 and "C3" in info.value.allowed


def test_end_effector_signal_that_is_not_C2_is_refused(tmp_path: Path) -> None:
    doc = _paper_doc()
    doc["end_effector"]["z"][1]["step"]["order"] = 3
    path = _write(tmp_path, doc)
    with pytest.raises(ConfigError) as info:
        load_trajectory(path)
    assert info.value.field == "end_effector.z[1].step.order" and "C2" in info.value.allowed
    assert str(path) in str(info.value)


def _stopping_path(doc: dict) -> dict:
    doc["platform"]["x"] = [{"poly": [0.0, 0.075, -0.001875]}]  # x' = 0.075 - 0.00375 t: zero at t = 20 s
    doc["platform"]["y"] = 0.0
    return doc


def test_reference_speed_that_reaches_zero_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as info:
        load_trajectory(_write(tmp_path, _stopping_path(_paper_doc())))
    assert info.value.field == "platform" and "v_r > 0" in info.value.allowed
    assert "at t = 19.7" in str(info.value.value)  # the first sample with v_r < 1 mm/s


def test_path_that_reverses_between_samples_is_refused(tmp_path: Path) -> None:
    # Sampled every 0.7 s, v_r never drops below 1 mm/s at a sample, but the heading flips by pi.
    with pytest.raises(ConfigError) as info:
        load_trajectory(_write(tmp_path, _stopping_path(_paper_doc())), check_step=0.7)
    assert info.value.field == "platform" and "v_r > 0" in info.value.allowed and "reverses" in str(info.value.value)


def test_end_effector_out_of_reach_is_refused_with_the_reach(tmp_path: Path) -> None:
    doc = _paper_doc()
    doc["end_effector"]["radius"] = 0.43  # beyond L2 + L3 = 0.32 m from the shoulder
    with pytest.raises(ConfigError) as info:
        load_trajectory(_write(tmp_path, doc))
    assert info.value.field == "end_effector"
    assert "[0.0800, 0.3200] m" in info.value.allowed  # |L2 - L3|, L2 + L3
    assert "from the shoulder" in str(info.value.value) and "t = 0 s" in str(info.value.value)


def test_end_effector_path_through_the_stretched_elbow_is_refused(tmp_path: Path) -> None:
    doc = _paper_doc()
    doc["end_effector"]["radius"][1]["step"]["delta"] = 0.2  # 0.23 -> 0.43 m: stretches the arm on the way
    with pytest.raises(ConfigError) as info:
        load_trajectory(_write(tmp_path, doc))
    assert info.value.field == "end_effector" and "singular" in info.value.allowed


def test_end_effector_on_the_joint_1_axis_is_refused(tmp_path: Path) -> None:
    doc = _paper_doc()
    doc["end_effector"]["radius"][1]["step"]["delta"] = -0.225
    with pytest.raises(ConfigError, match="joint-1 axis"):
        load_trajectory(_write(tmp_path, doc))


@pytest.mark.parametrize(
    ("mutate", "field"),
    [
        (lambda d: d.pop("duration"), "duration"),
        (lambda d: d.update(duration=-1.0), "duration"),
        (lambda d: d.update(elbow="sideways"), "elbow"),
        (lambda d: d.update(speed=3), ".speed"),
        (lambda d: d["platform"].update(x=[{"poly": ["fast"]}]), "platform.x[0].poly[0]"),
        (lambda d: d["platform"].update(x=[{"spline": [1, 2]}]), "platform.x[0]"),
        (lambda d: d["platform"]["y"][1]["sine"].update(period=0.0), "platform.y[1].sine.period"),
        (lambda d: d["end_effector"].update(frame="base"), "end_effector.frame"),
        (lambda d: d["end_effector"]["z"][1]["step"].update(t1=-1.0), "end_effector.z[1].step.t1"),
        (lambda d: d["initial_state"].update(arm_error=[0.1, 0.2]), "initial_state.arm_error"),
        (lambda d: d["initial_state"].update(arm_error=[0.1, 0.2, float("nan")]), "initial_state.arm_error[2]"),
    ],
)
def test_malformed_fields_are_refused_by_name(tmp_path: Path, mutate, field: str) -> None:  # noqa: ANN001
    doc = _paper_doc()
    mutate(doc)
    with pytest.raises(ConfigError) as info:
        load_trajectory(_write(tmp_path, doc))
    assert field in info.value.field


def test_unknown_name_lists_the_families() -> None:
    with pytest.raises(ConfigError, match="paper"):
        load_trajectory("no_such_family")


# -------------------------------------------------------------------------------------- CSV


def _csv_from(traj: Trajectory, path: Path, *, step: float = 0.01, tweak=None) -> Path:  # noqa: ANN001
    lines = ["t,x,y,ee_x,ee_y,ee_z"]
    n = int(round(traj.duration / step))
    for k in range(n + 1):
        t = k * step
        ref = traj.reference(t)
        g = (ref.platform.x_r, ref.platform.y_r)  # d = 0: C is the axle midpoint G
        row = [t, *g, *ref.p_des]
        if tweak is not None:
            row = tweak(t, row)
        lines.append(",".join(f"{v:.12g}" for v in row))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_sampled_csv_reproduces_the_parametric_trajectory(tmp_path: Path) -> None:
    ref_traj = load_trajectory("paper")
    traj = load_trajectory(_csv_from(ref_traj, tmp_path / "paper.csv"))
    assert traj.duration == pytest.approx(40.0)
    for t in (5.0, 20.004, 33.3):
        a, b = traj.reference(t), ref_traj.reference(t)
        np.testing.assert_allclose(a.platform.q_v_r, b.platform.q_v_r, atol=1e-8)
        np.testing.assert_allclose(a.platform.V_ref, b.platform.V_ref, atol=1e-7)
        np.testing.assert_allclose(a.arm.q_r_des, b.arm.q_r_des, atol=1e-6)
        np.testing.assert_allclose(a.arm.q_r_des_dot, b.arm.q_r_des_dot, atol=1e-5)


def test_csv_with_a_kink_is_not_C2_and_is_refused(tmp_path: Path) -> None:
    def kink(t: float, row: list[float]) -> list[float]:
        row[5] += 0.02 * max(0.0, t - 10.0)  # ee_z gains a slope at t = 10 s
        return row

    path = _csv_from(load_trajectory("line"), tmp_path / "kink.csv", tweak=kink)
    with pytest.raises(ConfigError) as info:
        load_trajectory(path)
    assert info.value.field == "column ee_z" and "C2" in info.value.allowed and "t = 10" in str(info.value.value)


def test_csv_with_uneven_time_steps_is_refused(tmp_path: Path) -> None:
    path = _csv_from(load_trajectory("line"), tmp_path / "uneven.csv")
    lines = path.read_text(encoding="utf-8").splitlines()
    del lines[50]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="column t"):
        load_trajectory(path)


def test_csv_with_a_non_number_names_line_and_column(tmp_path: Path) -> None:
    path = _csv_from(load_trajectory("line"), tmp_path / "bad.csv")
    lines = path.read_text(encoding="utf-8").splitlines()
    fields = lines[7].split(",")
    fields[2] = "nan"
    lines[7] = ",".join(fields)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_trajectory(path)
    assert info.value.field == "line 8, column y"



def _with_comments(path: Path) -> list[str]:
    """The file's lines with a comment and a blank line before the header and among the samples."""
    lines = path.read_text(encoding="utf-8").splitlines()
    return ["# sampled from the line family", "", lines[0], "  # samples", *lines[1:6], "", *lines[6:]]


def test_csv_errors_name_the_files_own_line_with_comments_and_blank_lines(tmp_path: Path) -> None:
    path = _csv_from(load_trajectory("line"), tmp_path / "commented.csv")
    lines = _with_comments(path)
    assert lines[10].count(",") == 5  # the 6th sample, file line 11
    fields = lines[10].split(",")
    fields[2] = "nan"
    lines[10] = ",".join(fields)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_trajectory(path)
    assert info.value.field == "line 11, column y"
    lines[10] = lines[10] + ",0.0"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_trajectory(path)
    assert info.value.field == "line 11"


def test_csv_time_errors_name_the_files_own_line_with_comments_and_blank_lines(tmp_path: Path) -> None:
    path = _csv_from(load_trajectory("line"), tmp_path / "commented.csv")
    lines = _with_comments(path)
    del lines[11]  # the sample at 0.06 s, after the blank line: the step breaks at file line 12 (0.07 s)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_trajectory(path)
    assert info.value.field == "line 12, column t" and info.value.value == pytest.approx(0.07)
    late = _csv_from(load_trajectory("line"), tmp_path / "late.csv", tweak=lambda t, row: [t + 0.5, *row[1:]])
    late.write_text("\n".join(_with_comments(late)) + "\n", encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_trajectory(late)
    assert info.value.field == "line 5, column t" and info.value.value == pytest.approx(0.5)  # the first sample



@pytest.mark.parametrize("suffix", [".yaml", ".csv"])
def test_a_trajectory_file_that_is_not_utf8_is_a_config_error_naming_it(suffix: str, tmp_path: Path) -> None:
    path = tmp_path / f"latin1{suffix}"
    path.write_bytes("# trajectoire d\xe9mo\n".encode("latin-1"))
    with pytest.raises(ConfigError) as info:
        load_trajectory(path)
    assert info.value.source == str(path) and info.value.field == "encoding"
    assert "byte 0xe9 at offset 15" in str(info.value) and "UTF-8 text (a trajectory file)" in str(info.value)


@pytest.mark.parametrize("suffix", [".yaml", ".csv"])
def test_an_unreadable_trajectory_file_is_a_config_error_naming_it(suffix: str, tmp_path: Path,
                                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    import mm_description.files

    path = tmp_path / f"locked{suffix}"
    path.write_text("t,x,y,ee_x,ee_y,ee_z\n", encoding="utf-8")

    def refuse(file: object, *args: object, **kwargs: object) -> None:
        raise PermissionError(13, "Permission denied", str(file))

    monkeypatch.setattr(mm_description.files, "open", refuse, raising=False)  # root reads any mode bits
    with pytest.raises(ConfigError) as info:
        load_trajectory(path)
    assert info.value.source == str(path) and "a readable trajectory file (Permission denied)" in str(info.value)



def test_a_trajectory_file_with_an_integer_past_the_digit_limit_is_a_config_error(tmp_path: Path) -> None:
    path = tmp_path / "huge.yaml"
    path.write_text("duration: 1" + "0" * 5000 + "\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="valid YAML") as info:
        load_trajectory(path)
    assert info.value.source == str(path)


def test_wrap_angle_stays_in_minus_pi_pi() -> None:
    assert wrap_angle(3 * math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-3.0) == pytest.approx(-3.0)


def test_initial_errors_are_replaced_component_by_component_and_a_bad_key_is_named() -> None:
    from mm_control.trajectory_file import load_trajectory

    traj = load_trajectory("paper")
    moved = traj.with_initial_errors({"arm_error[1]": 0.0, "platform_error[2]": 0.05})
    assert moved.initial.arm_error == (traj.initial.arm_error[0], 0.0, traj.initial.arm_error[2])
    assert moved.initial.platform_error == (0.0, 0.0, 0.05)
    assert moved.initial_state()[0][2] == pytest.approx(traj.initial_state()[0][2] - 0.05)  # q_v = q_v_r - e(0)
    assert traj.initial.arm_error == (-0.14, -0.14, -0.26)  # the original is unchanged
    with pytest.raises(ValueError, match=r"'arm_error\[3\]'; allowed: platform_error\[i\] or arm_error\[i\]"):
        traj.with_initial_errors({"arm_error[3]": 0.0})
