"""Motion filters: band gains (LCT / DCT / harmonic domains), per-harmonic
edits, texture gain — each against analytic cases."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import fft as sp_fft

from motioncore import LappedCosineTransform, Motion, ParameterError, decompose_harmonics, synthesize
from motioncore.filters import edit_harmonics, equalize, texture_gain

FPS = 120.0


def harmonic_signal(n: int = 720, f0: float = 1.0):
    t = np.arange(n) / FPS
    phi = 2 * np.pi * f0 * t
    parts = [2.0 * np.cos(phi + 0.3), 0.8 * np.cos(2 * phi - 0.7), 0.3 * np.cos(3 * phi + 1.1)]
    return parts, t


def test_lct_band_zero_gain_removes_exactly_that_band():
    lct = LappedCosineTransform(120)
    freqs = lct.frequencies_hz(FPS)  # 0.25 Hz bins
    rng = np.random.default_rng(0)
    low = np.zeros((2, 6, 120))
    high = np.zeros((2, 6, 120))
    low[..., (freqs > 0.5) & (freqs < 1.5)] = rng.standard_normal((2, 6, int(np.sum((freqs > 0.5) & (freqs < 1.5)))))
    high[..., (freqs > 3.0) & (freqs < 6.0)] = rng.standard_normal((2, 6, int(np.sum((freqs > 3.0) & (freqs < 6.0)))))
    x_low = lct.inverse(low, n_frames=720)
    x_high = lct.inverse(high, n_frames=720)
    x = x_low + x_high
    y = equalize(x, fps=FPS, bands=[(3.0, 6.0, 0.0)], domain="lct", block_length=120)
    assert np.abs(y - x_low).max() < 1e-10
    y2 = equalize(x, fps=FPS, bands=[(3.0, 6.0, 2.5)], domain="lct", block_length=120)
    assert np.abs(y2 - (x_low + 2.5 * x_high)).max() < 1e-10


def test_dct_band_zero_gain_removes_exactly_that_band():
    n = 500
    basis = sp_fft.idct(np.eye(n)[[20, 21, 90]], type=2, norm="ortho", axis=-1)  # bins 2.4, 2.52, 10.8 Hz
    x = (3 * basis[0] - basis[1] + 0.5 * basis[2])[None]
    y = equalize(x, fps=FPS, bands=[(10.0, 12.0, 0.0)], domain="dct")
    assert np.abs(y[0] - (3 * basis[0] - basis[1])).max() < 1e-12


@pytest.mark.parametrize("domain", ["lct", "dct", "harmonic"])
def test_unit_gains_are_the_identity(domain):
    parts, t = harmonic_signal()
    rng = np.random.default_rng(1)
    x = np.stack([sum(parts) + 0.1 * rng.standard_normal(t.size) + 3 * t, -sum(parts)])
    y = equalize(x, fps=FPS, bands=[(0.0, 2.0, 1.0), (2.0, 60.0, 1.0)], domain=domain)
    assert np.abs(y - x).max() < 1e-9


def test_harmonic_domain_band_removes_the_partial_in_it():
    parts, t = harmonic_signal()
    x = sum(parts)[None]
    y = equalize(x, fps=FPS, bands=[(1.5, 2.5, 0.0)], domain="harmonic")
    d = decompose_harmonics(x, fps=FPS)
    # the decomposed second partial is gone (up to the residual's own content
    # in that band, which the DCT removes too) ...
    assert np.abs(y - (x - d.partials[:, 1])).max() < 0.01
    # ... which is the analytic one, away from the ends
    assert np.abs(y[0, 60:-60] - (parts[0] + parts[2])[60:-60]).max() < 0.03


def test_edit_harmonics_gain_and_phase():
    parts, t = harmonic_signal()
    x = np.stack([sum(parts), 0.5 * sum(parts) + 10])
    assert np.abs(edit_harmonics(x, fps=FPS) - x).max() < 1e-10
    assert np.abs(edit_harmonics(x, fps=FPS, gains={1: 1.0}, phase_shifts={2: 0.0}) - x).max() < 1e-10
    inner = slice(60, -60)
    no_second = edit_harmonics(x, fps=FPS, gains={2: 0.0})
    assert np.abs(no_second[0, inner] - (parts[0] + parts[2])[inner]).max() < 0.03
    assert np.abs(no_second[1, inner] - (0.5 * (parts[0] + parts[2]) + 10)[inner]).max() < 0.02
    # a half-cycle shift of the fundamental flips it; a doubled third partial
    edited = edit_harmonics(x, fps=FPS, gains={3: 2.0}, phase_shifts={1: np.pi})
    expected = -parts[0] + parts[1] + 2 * parts[2]
    assert np.abs(edited[0, inner] - expected[inner]).max() < 0.05


def test_texture_gain():
    parts, t = harmonic_signal()
    rng = np.random.default_rng(2)
    noise = 0.2 * rng.standard_normal(t.size)
    x = (sum(parts) + noise)[None]
    assert np.abs(texture_gain(x, fps=FPS, gain=1.0) - x).max() < 1e-10
    d = decompose_harmonics(x, fps=FPS)
    assert np.abs(texture_gain(x, fps=FPS, gain=3.0) - (x + 2.0 * d.residual)).max() < 1e-10
    calm = texture_gain(x, fps=FPS, gain=0.0)
    inner = slice(60, -60)
    # most of the noise is gone; the clean motion stays
    assert np.std((calm - sum(parts))[0, inner]) < 0.35 * np.std(noise)


def test_wrapped_rotation_channels_come_back_exactly():
    n = 600
    t = np.arange(n) / FPS
    angle = 175 + 20 * np.cos(2 * np.pi * 1.2 * t)
    wrapped = (angle + 180) % 360 - 180
    motion = Motion.from_fps(np.stack([wrapped, 5 * np.cos(2 * np.pi * 1.2 * t)]), ["Hips.Yrotation", "Hips.Xposition"], fps=FPS)
    for out in (
        equalize(motion, bands=[(0.0, 50.0, 1.0)]),
        edit_harmonics(motion),
        texture_gain(motion, gain=1.0),
    ):
        assert np.abs(out - motion.data).max() < 1e-9
    # a real edit filters the unwrapped path and keeps the wraps where they were
    half = edit_harmonics(motion, gains={1: 0.5})
    jumps_in = np.nonzero(np.abs(np.diff(motion.data[0])) > 180)[0]
    jumps_out = np.nonzero(np.abs(np.diff(half[0])) > 180)[0]
    assert jumps_in.size > 0 and np.array_equal(jumps_in, jumps_out)
    off = np.mod(half[0] - 175 - 10 * np.cos(2 * np.pi * 1.2 * t) + 180, 360) - 180
    assert np.abs(off[60:-60]).max() < 0.1


def test_channels_limit_what_is_filtered():
    parts, t = harmonic_signal()
    x = np.stack([sum(parts), sum(parts)])
    y = edit_harmonics(x, fps=FPS, gains={1: 0.0}, channels=[1])
    assert np.array_equal(y[0], x[0])
    assert np.abs(y[1, 60:-60] - (parts[1] + parts[2])[60:-60]).max() < 0.03


@pytest.mark.parametrize(
    "call",
    [
        lambda x: equalize(x, fps=FPS, bands=[(2.0, 1.0, 0.0)]),
        lambda x: equalize(x, fps=FPS, bands=[(-1.0, 1.0, 0.0)]),
        lambda x: equalize(x, fps=FPS, bands=[(1.0, 2.0, float("nan"))]),
        lambda x: equalize(x, fps=FPS, bands=[(1.0, 2.0)]),
        lambda x: equalize(x, fps=FPS, bands=[(1.0, 2.0, 0.0)], domain="wavelet"),
        lambda x: equalize(x, fps=FPS, bands=[(1.0, 2.0, 0.0)], domain="lct", block_length=1),
        lambda x: edit_harmonics(x, fps=FPS, gains={0: 1.0}),
        lambda x: edit_harmonics(x, fps=FPS, gains={7: 1.0}),
        lambda x: edit_harmonics(x, fps=FPS, phase_shifts={1: float("inf")}),
        lambda x: texture_gain(x, fps=FPS, gain="loud"),
        lambda x: texture_gain(x, gain=1.0),
    ],
)
def test_bad_parameters(call):
    parts, t = harmonic_signal()
    with pytest.raises(ParameterError):
        call(sum(parts)[None])


# --------------------------------------------------------------------------
# a motion is filtered as its pose signals (issue 12)
# --------------------------------------------------------------------------
from motioncore import Joint, Skeleton  # noqa: E402
from motioncore.pose_signals import quat_conj, quat_from_euler, quat_log, quat_mul, to_pose_signals  # noqa: E402
from tests.conftest import read_corpus_motion  # noqa: E402

WALKER = Skeleton(joints=(
    Joint("Hips", None, (0.0, 0.0, 0.0),
          ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")),
    Joint("LeftUpLeg", 0, (10.0, 0.0, 0.0), ("Zrotation", "Xrotation", "Yrotation"), end_site=(0.0, -40.0, 0.0)),
    Joint("Spine", 0, (0.0, 10.0, 0.0), ("Zrotation", "Xrotation", "Yrotation"), end_site=(0.0, 30.0, 0.0)),
))


def circle_walker(n: int = 720, turn_deg_s: float = 40.0) -> Motion:
    """A walker on a circle (heading winding through ±180°, stored wrapped),
    a leg swinging 1.2 Hz with a 3.6 Hz ripple, a spine rolling near gimbal."""
    t = np.arange(n) / FPS
    ph = 2 * np.pi * 1.2 * t
    heading = 170.0 + turn_deg_s * t + 4 * np.sin(ph)
    speed = 120.0  # cm/s forward
    h = np.radians(170.0 + turn_deg_s * t)
    step = speed / FPS
    x = np.cumsum(step * np.sin(h)) + 2 * np.sin(ph)
    z = np.cumsum(step * np.cos(h))
    rows = [x, 90 + 2 * np.sin(2 * ph), z,
            3 * np.sin(ph), 2 * np.cos(ph), (heading + 180) % 360 - 180,
            5 * np.sin(ph + 0.3), 30 * np.sin(ph) + 4 * np.sin(3 * ph), 3 * np.cos(ph),
            10 * np.sin(ph), 80 + 5 * np.sin(ph), 20 * np.cos(ph)]
    return Motion.from_fps(np.stack(rows), WALKER.channel_names(), fps=FPS, skeleton=WALKER)


def signals_about_input(out: np.ndarray, motion: Motion) -> np.ndarray:
    """``out``'s pose signals in the input's frame: log maps about the input's
    mean rotations (to_pose_signals would take the output's own), rates as they are."""
    x_in, pose = to_pose_signals(motion.data, motion.channels, fps=motion.fps)
    sig, _ = to_pose_signals(out, motion.channels, fps=motion.fps)
    for b in pose.batches:
        q = quat_from_euler(b.order, out[b.rows].transpose(1, 0, 2))
        sig[b.rows] = np.degrees(quat_log(quat_mul(quat_conj(b.means)[:, :, None], q))).transpose(1, 0, 2)
    return sig


@pytest.mark.parametrize("call", [
    lambda m: equalize(m, bands=[(0.0, 60.0, 1.0)], domain="lct"),
    lambda m: equalize(m, bands=[(0.0, 60.0, 1.0)], domain="dct"),
    lambda m: equalize(m, bands=[(0.0, 60.0, 1.0)], domain="harmonic"),
    lambda m: edit_harmonics(m, gains={1: 1.0}),
    lambda m: texture_gain(m, gain=1.0),
])
def test_unit_gains_give_the_motion_back_wraps_included(call):
    motion = circle_walker()
    assert (np.abs(np.diff(motion.data[5])) > 180).any()  # the stored heading wraps
    out = call(motion)
    assert np.abs(out - motion.data).max() <= 1e-9 * np.abs(motion.data).max()


def test_a_zero_band_removes_exactly_that_band_of_the_pose_signals():
    motion = circle_walker()
    x_in, _ = to_pose_signals(motion.data, motion.channels, fps=FPS)
    out = equalize(motion, bands=[(3.0, 60.0, 0.0)], domain="dct")
    expected = _dct_band_cut(x_in, 3.0)
    got = signals_about_input(out, motion)
    # A rate's last value is the step after the last frame, which no motion
    # holds (pose_signals extrapolates it; the undo never reads it).
    assert np.abs(got - expected)[:, :-1].max() / np.abs(x_in).max() < 1e-9
    # ... which is not what cutting the band of the Euler channels gives
    euler = _dct_band_cut(np.unwrap(motion.data, period=360.0, axis=-1), 3.0)
    assert np.abs(signals_about_input(euler, motion) - expected).max() > 0.1


def _dct_band_cut(x: np.ndarray, lo_hz: float) -> np.ndarray:
    n = x.shape[-1]
    coef = sp_fft.dct(x, type=2, norm="ortho", axis=-1)
    coef[:, np.arange(n) * FPS / (2.0 * n) >= lo_hz] = 0.0
    return sp_fft.idct(coef, type=2, norm="ortho", axis=-1)


def test_the_root_is_filtered_as_rates_and_integrated_back():
    motion = circle_walker()
    # Cutting everything above 1 Hz keeps the walker on its circle at its speed
    # and turning rate (a low-pass of the world X/Z path would too, but):
    smooth = equalize(motion, bands=[(1.0, 60.0, 0.0)], domain="dct")
    px, pz, yaw = 0, 2, 5
    def speed(d):
        return np.hypot(np.diff(d[px]), np.diff(d[pz])).mean() * FPS
    def turn(d):
        return np.diff(np.unwrap(d[yaw], period=360.0)).mean() * FPS
    assert speed(smooth) == pytest.approx(speed(motion.data), rel=0.02)
    assert turn(smooth) == pytest.approx(turn(motion.data), rel=0.02)
    # ... and the travel is a velocity: removing its 0 Hz bin stops the walker,
    # where on world positions it would only move the path's mean.
    still = equalize(motion, bands=[(0.0, 0.01, 0.0)], domain="dct", channels=["Hips.Zposition"])
    assert speed(still) < 0.1 * speed(motion.data)
    # the travel is one signal: naming Z filters X too; the rest is untouched
    assert not np.allclose(still[px], motion.data[px])
    assert np.array_equal(still[1], motion.data[1])
    assert np.abs(still[3:] - motion.data[3:]).max() < 1e-9


def test_a_named_rotation_channel_filters_its_joints_rotation_only():
    motion = circle_walker()
    out = equalize(motion, bands=[(2.0, 60.0, 0.0)], channels=["LeftUpLeg.Xrotation"], domain="dct")
    leg = [6, 7, 8]
    others = [i for i in range(motion.n_channels) if i not in leg]
    assert np.array_equal(out[others], motion.data[others])
    assert np.abs(out[7] - motion.data[7]).max() > 1.0  # the 3.6 Hz ripple is gone
    got = signals_about_input(out, motion)
    x_in, _ = to_pose_signals(motion.data, motion.channels, fps=FPS)
    np.testing.assert_allclose(got[leg], _dct_band_cut(x_in[leg], 2.0), atol=1e-9)


@pytest.mark.parametrize("name", ["mixamo_walk_in_circle_60fps", "pfnn_NewCaptures10_000_walk"])
def test_corpus_filters_stay_on_the_inputs_euler_branch(name):
    from motioncore.rotations import joint_rotations

    motion = read_corpus_motion(name)
    out = equalize(motion, bands=[(0.0, 60.0, 1.0)])
    assert np.abs(out - motion.data).max() <= 1e-9 * np.abs(motion.data).max()
    cut = equalize(motion, bands=[(4.0, 8.0, 0.5)])
    assert np.abs(cut - motion.data).max() > 1.0
    # Frame by frame on the input's branch: no 360° (or 180° branch) offset
    # anywhere away from gimbal lock, where the two Euler triples of one
    # rotation are far apart (near it, |middle| → 90°, they merge and the file
    # itself switches between them).
    for jr in joint_rotations(motion.channels):
        if jr.axes_used != 3:
            continue
        rows = list(jr.rows)
        clear = (np.abs(motion.data[rows[1]]) < 75.0) & (np.abs(cut[rows[1]]) < 75.0)
        assert np.abs(cut[rows][:, clear] - motion.data[rows][:, clear]).max(initial=0.0) < 60.0, jr.joint
