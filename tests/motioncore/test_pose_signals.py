"""Rotations as rotations and the root as a game engine sees it (issue 12):
motioncore.pose_signals against scipy, its round trip, and retime on a
walker that turns."""

from __future__ import annotations


import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from motioncore import Motion, retime
from motioncore import harmonics
from motioncore.pose_signals import (
    euler_from_quat,
    from_pose_signals,
    quat_exp,
    quat_from_euler,
    quat_log,
    quat_mean,
    quat_mul,
    to_pose_signals,
)
from tests.conftest import read_corpus_motion

FPS = 60.0
ORDERS = ("ZXY", "ZYX", "XYZ", "YXZ", "YZX", "XZY")


def _angles(n: int = 500, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform([-180, -89, -180], [180, 89, 180], (n, 3))


@pytest.mark.parametrize("order", ORDERS)
def test_quaternion_kit_matches_scipy(order: str) -> None:
    e = _angles()
    ref = Rotation.from_euler(order, e, degrees=True)
    q = quat_from_euler(order, e.T)
    assert np.allclose(np.abs((q.T * ref.as_quat()).sum(axis=1)), 1.0, atol=1e-12)
    np.testing.assert_allclose(euler_from_quat(order, q).T, ref.as_euler(order, degrees=True),
                               atol=1e-9)
    other = Rotation.from_euler(order, _angles(seed=1), degrees=True)
    product = quat_mul(q, other.as_quat().T).T
    assert np.allclose(np.abs((product * (ref * other).as_quat()).sum(axis=1)), 1.0, atol=1e-12)
    rv = quat_log(q)
    np.testing.assert_allclose(rv.T, ref.as_rotvec(), atol=1e-9)
    back = quat_exp(rv)
    assert np.allclose(np.abs((back * q).sum(axis=0)), 1.0, atol=1e-12)
    near = Rotation.from_euler(order, 0.2 * e[:50], degrees=True)  # within 180° of each other
    mean = quat_mean(near.as_quat().T[:, None, :])[:, 0]
    assert abs(abs(mean @ near.mean().as_quat()) - 1.0) < 1e-9


def _circle_walker(n: int = 1200, radius: float = 200.0, period: float = 60.0) -> Motion:
    """A root walking a circle (yaw winding past ±180° in the file, as exporters
    write it), bobbing, its legs swinging in anti-phase, a knee near gimbal lock."""
    t = np.arange(n)
    omega = 2 * np.pi / (8 * period)  # one lap in 8 cycles
    phase = 2 * np.pi * t / period
    heading = omega * t
    # facing +Z turned by the heading about +Y: forward is (sin h, cos h) in (x, z)
    x = radius * (1 - np.cos(heading))
    z = radius * np.sin(heading)
    y = 90 + 2 * np.cos(2 * phase)
    yaw = (np.degrees(heading) + 180) % 360 - 180
    rows = {
        "Hips.Xposition": x, "Hips.Yposition": y, "Hips.Zposition": z,
        "Hips.Zrotation": 3 * np.sin(phase), "Hips.Xrotation": 4 * np.sin(2 * phase),
        "Hips.Yrotation": yaw,
        "LeftUpLeg.Zrotation": 5 * np.sin(phase), "LeftUpLeg.Xrotation": 30 * np.sin(phase),
        "LeftUpLeg.Yrotation": 2 * np.cos(phase),
        "RightUpLeg.Zrotation": -5 * np.sin(phase), "RightUpLeg.Xrotation": -30 * np.sin(phase),
        "RightUpLeg.Yrotation": -2 * np.cos(phase),
        "Knee.Zrotation": 20 * np.sin(phase), "Knee.Xrotation": 85 + 4 * np.sin(phase),
        "Knee.Yrotation": 10 * np.cos(phase),
    }
    return Motion.from_fps(np.array(list(rows.values())), list(rows), fps=FPS)


def test_round_trip_gives_the_input_back() -> None:
    m = _circle_walker()
    x, pose = to_pose_signals(m.data, m.channels, fps=m.fps)
    assert pose.root is not None and pose.root.joint == "Hips"
    # the signals are continuous: no row jumps (the yaw wraps in the file)
    assert np.abs(np.diff(m.data[5])).max() > 300
    assert np.abs(np.diff(x, axis=1)).max() < 20
    back = from_pose_signals(x, pose)
    rot = np.array([c.endswith("rotation") for c in m.channels])
    np.testing.assert_allclose(back[~rot], m.data[~rot], atol=1e-9)
    # rotations: the same rotations, on the branch that follows the first frame
    for joint in ("Hips", "LeftUpLeg", "Knee"):
        rows = [m.channel_index(f"{joint}.{a}rotation") for a in "ZXY"]
        a = Rotation.from_euler("ZXY", m.data[rows].T, degrees=True)
        b = Rotation.from_euler("ZXY", back[rows].T, degrees=True)
        assert (a.inv() * b).magnitude().max() < 1e-9
        assert np.abs(np.diff(back[rows], axis=1)).max() < 20  # no 360° jump
    assert np.array_equal(x, to_pose_signals(m.data, m.channels, fps=m.fps)[0])  # deterministic


@pytest.mark.parametrize("factor", [0.5, 2.0, 3.3])
@pytest.mark.parametrize("method", ["auto", "lct", "lct-coefficients", "harmonic"])
def test_a_walker_on_a_circle_keeps_its_speed_and_turning_rate(method: str, factor: float) -> None:
    m = _circle_walker()
    result = retime(m, factor=factor, method=method)
    out = result.data
    assert out.shape == (m.n_channels, round(factor * m.n_frames))

    def speed_and_turn(d: np.ndarray) -> tuple[float, float]:
        steps = np.hypot(np.diff(d[0]), np.diff(d[2]))
        yaw = np.unwrap(np.radians(d[5]))
        return float(steps.mean() * FPS), float(np.degrees(np.diff(yaw).mean()) * FPS)

    v_in, w_in = speed_and_turn(m.data)
    v_out, w_out = speed_and_turn(out)
    assert v_out == pytest.approx(v_in, rel=0.02)
    assert w_out == pytest.approx(w_in, rel=0.03)
    # still on the circle (radius 200 about (200, 0)): a straight-line trend leaves it
    r = np.hypot(out[0] - 200.0, out[2])
    assert np.abs(r - 200.0).max() < 6.0
    assert result.report.root_motion["turn_rate_deg_per_s"] == pytest.approx(w_in, rel=0.03)
    assert result.report.cadence.startswith("kept")


def test_reparam_says_the_cadence_changes_and_plays_the_path_in_slow_motion() -> None:
    m = _circle_walker()
    result = retime(m, factor=2.0, method="reparam")
    assert result.report.path == "reparam"
    assert "steps slow down" in result.report.cadence and "feet will slide" in result.report.cadence
    # slow motion: the same path (half the speed, twice the time)
    assert result.data[0, -1] == pytest.approx(m.data[0, -1], abs=0.5)
    assert result.data[2, -1] == pytest.approx(m.data[2, -1], abs=0.5)
    fast = retime(m, factor=0.5, method="resample")
    assert "steps speed up" in fast.report.cadence


@pytest.mark.parametrize("method", ["auto", "lct", "lct-coefficients", "reparam", "resample",
                                    "harmonic"])
def test_factor_one_gives_the_input_back(method: str) -> None:
    # issue 12: lct altered a noisy sine by up to 0.17 at factor 1
    rng = np.random.default_rng(3)
    t = np.arange(600)
    x = np.sin(2 * np.pi * t / 47.3) + 0.1 * rng.standard_normal(600)
    result = retime(x, fps=FPS, factor=1.0, method=method)
    np.testing.assert_array_equal(result.data[0], x)
    assert result.report.path == "identity"
    m = _circle_walker()
    np.testing.assert_array_equal(retime(m, factor=1.0, method=method).data, m.data)


def test_the_coefficient_domain_path_is_selectable_and_close_to_overlap_add() -> None:
    t = np.arange(800)
    x = np.stack([np.sin(2 * np.pi * t / 40.4), 0.5 * np.cos(4 * np.pi * t / 40.4)])
    a = retime(x, fps=FPS, factor=2.0, method="lct")
    b = retime(x, fps=FPS, factor=2.0, method="lct-coefficients")
    assert a.report.path == "overlap-add" and b.report.path == "lct-coefficients"
    assert b.report.block_length == a.report.block_length and b.report.method == "lct"
    assert np.abs(a.data - b.data).max() < 0.05


def test_harmonics_lets_the_cycle_detectors_errors_propagate(monkeypatch) -> None:
    # issue 13: importlib / except Exception / TypeError-retry fallbacks hid them
    def broken(*args, **kwargs):
        raise RuntimeError("detector broke")

    monkeypatch.setattr(harmonics, "detect_cycles", broken)
    x = np.sin(2 * np.pi * np.arange(300) / 30.0)[None]
    with pytest.raises(RuntimeError, match="detector broke"):
        harmonics.decompose_harmonics(x, fps=FPS)


def _corpus(corpus_dir, name: str) -> Motion:
    return read_corpus_motion(name)


@pytest.mark.corpus
@pytest.mark.parametrize("name,paths", [
    ("pfnn_NewCaptures10_000_walk", ("overlap-add",)),
    ("pfnn_LocomotionFlat09_000_jog_run_walk", ("overlap-add",)),
    ("xia_angry_13_000_run", ("cycle-splice",)),
    ("xia_old_13_000_run", ("cycle-splice",)),
    ("mixamo_walk_in_circle_60fps", ("tile",)),  # it repeats itself: its phrase of strides
    ("xia_neutral_16_000_jump", ("reparam",)),
    ("xia_depressed_18_000_punch", ("reparam",)),
])
def test_auto_never_changes_the_cadence_of_a_walker(corpus_dir, name: str, paths) -> None:
    m = _corpus(corpus_dir, name)
    report = retime(m, factor=2.0).report
    assert report.path in paths, report.reason
    walks = paths != ("reparam",)
    assert report.cadence.startswith("kept") == walks
    assert report.reason  # says why


def test_a_prepared_plan_gives_the_same_answers_bit_for_bit() -> None:
    from motioncore import prepare_retime

    m = _circle_walker()
    plan = prepare_retime(m)
    for kwargs in ({"factor": 2.0}, {"factor": 0.5}, {"duration_s": 13.7, "loop": True},
                   {"frames": 1201}):
        fresh = retime(m, **kwargs)
        reused = retime(m, plan=plan, **kwargs)
        np.testing.assert_array_equal(reused.data, fresh.data)
        assert reused.report.to_dict() == fresh.report.to_dict()
    with pytest.raises(Exception, match="plan"):
        retime(m, factor=2.0, method="lct", plan=plan)
    with pytest.raises(Exception, match="plan"):
        retime(m.with_data(m.data * 1.01), factor=2.0, plan=plan)


def test_a_still_joint_comes_back_as_its_input_angles() -> None:
    """A joint whose angles never change is its mean on every frame: the undo
    writes its input angles for any signals of any length (issue 14: it is
    not converted), and a moving joint beside it is converted as before."""
    m = _circle_walker()
    data = m.data.copy()
    rows = [m.channel_index(f"Knee.{a}rotation") for a in "ZXY"]
    data[rows] = np.array([[12.5], [-40.0], [170.0]])  # held
    x, pose = to_pose_signals(data, m.channels, fps=m.fps)
    batch = next(b for b in pose.batches if any(jr.joint == "Knee" for jr in b.joints))
    assert batch.still_rows is not None and set(batch.still_rows.tolist()) == set(rows)
    assert np.abs(x[rows]).max() < 1e-9  # its log map about its mean: 0
    mixed = 0.5 * (x[:, :-1] + x[:, 1:])  # a mix of neighbouring frames, one shorter
    back = from_pose_signals(mixed, pose)
    assert back.shape == mixed.shape
    np.testing.assert_array_equal(back[rows], np.repeat(data[rows, :1], mixed.shape[1], axis=1))
    moving = [m.channel_index(f"LeftUpLeg.{a}rotation") for a in "ZXY"]
    assert np.ptp(back[moving], axis=1).max() > 1.0
