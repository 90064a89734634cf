"""Harmonic decomposition (paper §4.2, eq. (2)) and harmonic retiming (eq. (3)).

Every accuracy test uses a signal whose partials are known in closed form.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from motioncore import (
    HarmonicDecomposition,
    Motion,
    ParameterError,
    decompose_harmonics,
    retime_harmonic,
    synthesize,
)
from tests.conftest import CORPUS, corpus_available

FPS = 120.0
METHODS = ("stft", "gabor")


def chirp(n_cycles: float = 8.0, p_start: float = 95.0, p_end: float = 70.0):
    """Three partials on a linear chirp from period p_start to p_end frames."""
    f_a, f_b = FPS / p_start, FPS / p_end
    n = int(round(n_cycles * FPS / ((f_a + f_b) / 2)))
    t = np.arange(n) / FPS
    f = f_a + (f_b - f_a) * t / (n / FPS)
    phi = 2 * np.pi * np.cumsum(f) / FPS
    x = 3.0 * np.cos(phi) + 1.0 * np.cos(2 * phi + 0.4) + 0.5 * np.cos(3 * phi - 1.0) + 0.2 * t
    return x, f, n


def damped(n: int = 720, period: float = 80.0, gamma: float = 0.4):
    """A pendulum with viscous friction: amplitude 2·e^{−γt}, analytic."""
    t = np.arange(n) / FPS
    env = 2.0 * np.exp(-gamma * t)
    x = env * np.cos(2 * np.pi * FPS / period * t + 0.3) + 0.2 * env**2 * np.cos(4 * np.pi * FPS / period * t)
    return x, env


@pytest.mark.parametrize("method", METHODS)
def test_chirp_instantaneous_frequency_within_one_percent(method):
    x, f, n = chirp()
    d = decompose_harmonics(x[None], fps=FPS, method=method)
    margin = int(1.25 * 95)  # "away from the ends": 1.25 cycles at each end
    err = np.abs(d.frequencies_hz[0, 0, margin:-margin] / f[margin:-margin] - 1)
    assert err.max() < 0.01
    # the harmonics follow k·f0 as well
    err2 = np.abs(d.frequencies_hz[0, 1, margin:-margin] / (2 * f[margin:-margin]) - 1)
    assert err2.max() < 0.01
    # and the amplitudes of all three partials are found
    for k, a in ((0, 3.0), (1, 1.0), (2, 0.5)):
        assert np.abs(d.amplitudes[0, k, margin:-margin] / a - 1).max() < 0.03


def test_refinement_sharpens_the_ridge():
    x, f, n = chirp()
    m = int(1.25 * 95)
    raw = decompose_harmonics(x[None], fps=FPS, refine=False).fundamental_hz[0, m:-m]
    ref = decompose_harmonics(x[None], fps=FPS).fundamental_hz[0, m:-m]
    assert np.abs(ref / f[m:-m] - 1).max() < np.abs(raw / f[m:-m] - 1).max()


@pytest.mark.parametrize("method", METHODS)
def test_pendulum_with_friction_amplitude_within_three_percent(method):
    x, env = damped()
    d = decompose_harmonics(x[None], fps=FPS, method=method)
    margin = 40  # half a cycle
    err = np.abs(d.amplitudes[0, 0, margin:-margin] / env[margin:-margin] - 1)
    assert err.max() < 0.03
    # the second partial decays twice as fast, 0.2·env² (within 3 % of its
    # peak: its relative error grows as it vanishes into the first's leakage)
    second = 0.2 * env**2
    err2 = np.abs(d.amplitudes[0, 1, margin:-margin] - second[margin:-margin]) / second.max()
    assert err2.max() < 0.03
    # the frequency stays 1.5 Hz while the amplitude decays (beyond a cycle
    # from the ends, where the ridge's one-sided windows bias it)
    assert np.abs(d.frequencies_hz[0, 0, 80:-80] / 1.5 - 1).max() < 0.01


def test_synthesis_is_exact_and_partials_alone_are_the_clean_motion():
    rng = np.random.default_rng(3)
    n = 600
    t = np.arange(n) / FPS
    phi = 2 * np.pi * 1.25 * t
    clean = 10 * np.cos(phi + 0.2) + 4 * np.cos(2 * phi - 1.0) + 1.5 * np.cos(3 * phi + 2.0)
    trend = 30.0 + 25.0 * t  # root moving forward
    noise = 0.3 * rng.standard_normal(n)
    x = np.stack([clean + trend + noise, -clean + noise[::-1]])
    d = decompose_harmonics(x, fps=FPS)
    assert np.abs(synthesize(d) - x).max() < 1e-10
    inner = slice(48, -48)
    partials = synthesize(d, trend=False, residual=False)
    assert np.sqrt(np.mean((partials[0, inner] - clean[inner]) ** 2)) < 0.15
    assert np.sqrt(np.mean((partials[1, inner] + clean[inner]) ** 2)) < 0.15
    assert np.abs(d.trend[0, inner] - trend[inner]).max() < 0.3
    # a subset of partials: the first one only
    first = synthesize(d, partials=[1], trend=False, residual=False)
    assert np.sqrt(np.mean((first[0, inner] - 10 * np.cos(phi[inner] + 0.2)) ** 2)) < 0.15
    # phase offsets relative to the shared fundamental: channel 1 is half a cycle away
    lag = np.angle(np.exp(1j * (d.phase_offsets[1, 0] - d.phase_offsets[0, 0])))
    assert abs(abs(lag) - np.pi) < 0.05
    # the partials explain nearly all the detrended variance
    assert np.all(d.explained_variance > 0.99)


def test_strong_second_harmonic_does_not_capture_the_fundamental():
    # A hip's vertical bob: most energy at 2·f0. Partial 1 must stay at f0,
    # partial 2 at 2·f0, without jumping between them.
    n = 720
    t = np.arange(n) / FPS
    phi = 2 * np.pi * 1.0 * t
    x = 1.0 * np.cos(phi) + 4.0 * np.cos(2 * phi + 0.5)
    d = decompose_harmonics(x[None], fps=FPS)
    inner = slice(60, -60)
    assert np.abs(d.frequencies_hz[0, 0, inner] - 1.0).max() < 0.01
    assert np.abs(d.frequencies_hz[0, 1, inner] - 2.0).max() < 0.02
    assert np.abs(d.amplitudes[0, 0, inner] - 1.0).max() < 0.03
    assert np.abs(d.amplitudes[0, 1, inner] - 4.0).max() < 0.1


def test_each_channel_its_own_fundamental():
    x, f, n = chirp()
    p, env = damped(n=n)
    d = decompose_harmonics(np.stack([x, p]), fps=FPS, groups="each")
    assert d.fundamental_hz.shape == (2, n)
    m = int(1.25 * 95)
    assert np.abs(d.frequencies_hz[0, 0, m:-m] / f[m:-m] - 1).max() < 0.01
    assert np.abs(d.amplitudes[1, 0, 40:-40] / env[40:-40] - 1).max() < 0.03


def test_group_phase_relations_legs_half_a_cycle_apart():
    n = 600
    t = np.arange(n) / FPS
    phi = 2 * np.pi * 1.1 * t + 0.4 * np.sin(2 * np.pi * 0.2 * t)  # pace varies
    left = np.stack([20 * np.cos(phi), 35 * np.cos(phi - 0.6) + 5 * np.cos(2 * phi)])
    right = np.stack([20 * np.cos(phi + np.pi), 35 * np.cos(phi + np.pi - 0.6) + 5 * np.cos(2 * phi)])
    # an unrelated oscillator: incommensurate frequency, so no locked phase
    other = 10 * np.cos(2 * np.pi * 0.77 * t)[None]
    data = np.concatenate([left, right, other])
    names = ["LeftUpLeg.Xrotation", "LeftLeg.Xrotation", "RightUpLeg.Xrotation", "RightLeg.Xrotation", "Head.Yrotation"]
    motion = Motion.from_fps(data, names, fps=FPS)
    d = decompose_harmonics(
        motion,
        groups={"left": names[:2], "right": names[2:4], "head": names[4:]},
    )
    rel = {(r.reference, r.other): r for r in d.phase_relations}
    lr = rel[("left", "right")]
    assert abs(abs(lr.lag_cycles) - 0.5) < 0.02
    assert lr.strength == "strong" and lr.coherence > 0.95
    assert lr.multiple == 1
    assert rel[("left", "head")].strength == "weak"
    # both leg groups follow the varying pace (±7 %, every 5 s) with their own
    # Φ(t); a window of about three cycles smooths a little of its depth
    assert d.fundamental_phase.shape == (3, n)
    truth = 1.1 + 0.4 * 0.2 * np.cos(2 * np.pi * 0.2 * t)
    for g in (0, 1):
        assert np.abs(d.fundamental_hz[g, 60:-60] / truth[60:-60] - 1).max() < 0.03
        assert np.corrcoef(d.fundamental_hz[g, 60:-60], truth[60:-60])[0, 1] > 0.95


def test_to_dict_is_json_and_can_be_limited():
    x, env = damped()
    d = decompose_harmonics(np.stack([x, 2 * x]), fps=FPS)
    full = d.to_dict()
    json.dumps(full)
    assert len(full["amplitudes"][0][0]) == d.n_frames
    small = d.to_dict(max_frames=50, max_partials=2, channels=[1])
    text = json.dumps(small)
    assert len(small["times_s"]) <= 50
    assert np.array(small["amplitudes"]).shape == (1, 2, len(small["times_s"]))
    assert small["channels"] == ["channel_1"]
    assert "amplitudes" not in d.to_dict(include_series=False)
    assert len(text) < len(json.dumps(full))


def test_input_is_not_modified_and_results_are_read_only():
    x, env = damped()
    data = np.stack([x, x[::-1]])
    before = data.copy()
    d = decompose_harmonics(data, fps=FPS)
    assert np.array_equal(data, before)
    assert isinstance(d, HarmonicDecomposition)
    with pytest.raises(ValueError):
        d.amplitudes[0, 0, 0] = 1.0


def test_rotation_channels_are_unwrapped_first():
    n = 600
    t = np.arange(n) / FPS
    angle = 170 + 30 * np.cos(2 * np.pi * 1.2 * t)  # crosses +180
    wrapped = (angle + 180) % 360 - 180
    motion = Motion.from_fps(wrapped[None], ["Hips.Yrotation"], fps=FPS)
    d = decompose_harmonics(motion)
    assert np.abs(synthesize(d) - np.unwrap(wrapped, period=360)).max() < 1e-9
    assert np.abs(d.amplitudes[0, 0, 60:-60] - 30).max() < 0.5


@pytest.mark.parametrize(
    "kwargs",
    [
        {"method": "wavelet"},
        {"n_partials": 0},
        {"n_partials": 2.5},
        {"fundamental_hz": -1.0},
        {"fundamental_hz": 100.0},
        {"channels": ["nope"]},
        {"groups": "some"},
        {"groups": {"a": [0], "b": [0]}},
    ],
)
def test_bad_parameters_raise_parameter_error(kwargs):
    x, env = damped()
    with pytest.raises(ParameterError):
        decompose_harmonics(np.stack([x, x]), fps=FPS, **kwargs)


def test_array_without_fps_is_an_error():
    with pytest.raises(ParameterError, match="fps"):
        decompose_harmonics(np.zeros((1, 100)))
    with pytest.raises(ParameterError, match="frames"):
        decompose_harmonics(np.zeros((1, 8)), fps=FPS)


# -- the corpus ----------------------------------------------------------------
WALK_JOINTS = ("LeftUpLeg", "LeftLeg", "RightUpLeg", "RightLeg", "LeftFoot", "RightFoot", "LeftArm", "RightArm")


@pytest.mark.corpus
@pytest.mark.skipif(not corpus_available(), reason="corpus absent")
@pytest.mark.parametrize("name", ["cmu_12_01_walk.bvh", "xia_neutral_01_000_walk.bvh", "cmu_08_01_walk_cgspeed_dme.bvh"])
def test_corpus_walking_channels_six_partials_explain_ninety_percent(name):
    from motioncore import read_bvh

    path = CORPUS / name
    if not path.is_file():
        pytest.skip(f"{name} not in the corpus")
    motion = read_bvh(path)
    d = decompose_harmonics(motion, n_partials=6)
    assert np.abs(synthesize(d) - d.trend - d.residual - d.partials.sum(axis=1)).max() < 1e-9
    detrended = np.asarray(motion.data)[list(d.source_channels)] - d.trend
    spread = detrended.std(axis=1)
    checked = 0
    for joint in WALK_JOINTS:
        rows = [i for i, c in enumerate(d.channels) if c.split(".")[0] == joint and c.endswith("rotation")]
        if not rows:
            continue
        main = max(rows, key=lambda i: spread[i])  # the joint's swing axis
        assert d.explained_variance[main] >= 0.9, (joint, d.channels[main], d.explained_variance[main])
        checked += 1
    assert checked >= 6
    # the gait cycle is found: about one second per stride
    period_s = 1.0 / float(np.mean(d.fundamental_hz))
    assert 0.8 < period_s < 1.6


@pytest.mark.corpus
@pytest.mark.skipif(not corpus_available(), reason="corpus absent")
@pytest.mark.parametrize("name", ["cmu_12_01_walk.bvh", "xia_neutral_01_000_walk.bvh"])
def test_corpus_legs_are_half_a_cycle_apart(name):
    from motioncore import read_bvh

    path = CORPUS / name
    if not path.is_file():
        pytest.skip(f"{name} not in the corpus")
    motion = read_bvh(path)

    def flexion(*joints):
        return [c for c in motion.channels if c.split(".")[0] in joints and c.endswith("Xrotation")]

    groups = {"left_leg": flexion("LeftUpLeg", "LeftLeg"), "right_leg": flexion("RightUpLeg", "RightLeg")}
    d = decompose_harmonics(motion, groups=groups, channels=groups["left_leg"] + groups["right_leg"])
    (rel,) = d.phase_relations
    assert abs(abs(rel.lag_cycles) - 0.5) < 0.05
    assert rel.strength == "strong" and rel.multiple == 1


# -- harmonic retiming, eq. (3) --------------------------------------------------
def _period_frames(y: np.ndarray) -> float:
    """Period by the first autocorrelation maximum (not the estimator under test)."""
    y = y - y.mean()
    ac = np.correlate(y, y, "full")[y.size - 1 :]
    ac /= ac[0]
    lag = np.argmax((ac[1:-1] > ac[:-2]) & (ac[1:-1] > ac[2:]) & (ac[1:-1] > 0.3)) + 1
    a, b, c = ac[lag - 1], ac[lag], ac[lag + 1]
    return lag + 0.5 * (a - c) / (a - 2 * b + c)


@pytest.mark.parametrize("factor", [2.0, 0.6])
def test_retime_keeps_period_first_pose_and_length(factor):
    n = 600
    t = np.arange(n) / FPS
    phi = 2 * np.pi * 1.2 * t
    x = np.stack([np.cos(phi) + 0.3 * np.cos(2 * phi + 1), 2 * np.cos(phi + np.pi) + 2.0 * t])
    n_out = int(round(factor * n))
    y = retime_harmonic(x, fps=FPS, n_frames_out=n_out)
    assert y.shape == (2, n_out)
    assert np.abs(y[:, 0] - x[:, 0]).max() < 1e-9
    p_in = _period_frames(x[0])
    assert abs(_period_frames(y[0]) / p_in - 1) < 0.01
    # no jumps: the largest step is an ordinary one
    assert np.abs(np.diff(y[0])).max() <= 1.05 * np.abs(np.diff(x[0])).max()
    # the trend is extended at the input's velocity (2 units/s), not stretched
    trend = decompose_harmonics(y, fps=FPS).trend[1]
    slope = np.polyfit(np.arange(n_out)[60:-60] / FPS, trend[60:-60], 1)[0]
    assert abs(slope - 2.0) < 0.05
    # the coupling between the two channels (half a cycle) is kept
    frames = np.arange(n_out)
    swing = y[1] - np.polyval(np.polyfit(frames, y[1], 1), frames)
    corr = np.corrcoef(y[0], swing)[0, 1]
    assert corr < -0.9


def test_retime_amplitude_envelope_is_stretched():
    x, env = damped(n=720)
    y = retime_harmonic(x[None], fps=FPS, n_frames_out=1440)
    d = decompose_harmonics(y, fps=FPS)
    u = np.arange(1440) / 2.0
    expected = np.interp(u, np.arange(720), env)
    # The output's first and last cycles are the input's own, at their own
    # speed (no cycle exists before the first or after the last to mix
    # with), so the stretched decay is measured two input periods (160
    # output frames) in from either end.
    assert np.abs(d.amplitudes[0, 0, 160:-160] / expected[160:-160] - 1).max() < 0.05


def test_retime_texture_stays_at_its_own_frequencies():
    rng = np.random.default_rng(7)
    n = 960
    t = np.arange(n) / FPS
    from scipy import signal

    # texture band-passed around 8 Hz
    b, a = signal.butter(4, [6.0, 10.0], btype="band", fs=FPS)
    tex = signal.filtfilt(b, a, rng.standard_normal(n))
    tex *= 0.2 / tex.std()
    x = np.cos(2 * np.pi * 1.0 * t) + tex
    y = retime_harmonic(x[None], fps=FPS, n_frames_out=2 * n)[0]
    f, p_y = signal.welch(y - np.cos(2 * np.pi * 1.0 * np.arange(2 * n) / FPS), fs=FPS, nperseg=256)
    band = (f > 3) & (f < 20)
    peak = f[band][np.argmax(p_y[band])]
    assert 6.0 <= peak <= 10.0  # not 3–5 Hz: the texture was not stretched
    assert abs(np.std(y - np.cos(2 * np.pi * np.arange(2 * n) / FPS)) / 0.2 - 1) < 0.3


def test_retime_loop_meets_its_start():
    n = 640
    t = np.arange(n) / FPS
    phi = 2 * np.pi * 1.13 * t
    x = np.stack([np.cos(phi) + 0.4 * np.cos(2 * phi + 0.5), 3 * np.sin(phi) + 0.5 * t])
    y = retime_harmonic(x, fps=FPS, n_frames_out=1000, loop=True)
    step = np.abs(np.diff(y, axis=-1)).max(axis=-1)
    seam = np.abs(y[:, 0] - y[:, -1])
    assert np.all(seam <= 1.05 * step)
    # the velocity is continuous across the seam
    v_end = y[:, -1] - y[:, -2]
    v_seam = y[:, 0] - y[:, -1]
    acc = np.abs(np.diff(y, n=2, axis=-1)).max(axis=-1)
    assert np.all(np.abs(v_seam - v_end) <= 1.5 * acc)
    # frame 0 is (to the weights' smoothing across the seam) an input frame
    # (on the drift-free row: the loop drops the drift)
    assert np.abs(x[0] - y[0, 0]).min() < 0.01 * np.ptp(x[0])


def test_retime_parameters_are_checked():
    x = np.cos(np.arange(300) / 10.0)[None]
    with pytest.raises(ParameterError):
        retime_harmonic(x, fps=FPS, n_frames_out=1)
    with pytest.raises(ParameterError):
        retime_harmonic(x, fps=0, n_frames_out=100)
    with pytest.raises(ParameterError):
        retime_harmonic(x, fps=FPS, n_frames_out=100, period_frames=1.0)
    y = retime_harmonic(x, fps=FPS, n_frames_out=500, period_frames=2 * math.pi * 10)
    assert y.shape == (1, 500)


def _gait(n: int, *, seed: int = 3, n_channels: int = 6, texture: float = 0.05, posture: float = 0.0):
    """Channels of one gait at 1.1 Hz whose pace wobbles (±0.3 rad of phase):
    three harmonics with their own amplitudes and phases, amplitudes varying
    ±20 % over the clip, a little texture, and optionally a posture change
    (a half sine over the clip, ``posture`` × the channel's std)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FPS
    phi = 2 * np.pi * 1.1 * t + 0.3 * np.sin(2 * np.pi * 1.3 * t / t[-1])
    swell = 1.0 + 0.2 * np.sin(2 * np.pi * t / t[-1])
    rows = []
    for _ in range(n_channels):
        amps = rng.uniform(0.5, 2.0) * np.array([1.0, 0.5, 0.25])
        offs = rng.uniform(-np.pi, np.pi, 3)
        x = swell * sum(a * np.cos((k + 1) * phi + o) for k, (a, o) in enumerate(zip(amps, offs)))
        x += posture * x.std() * np.sin(np.pi * t / t[-1])
        rows.append(x + texture * x.std() * rng.standard_normal(n))
    return np.stack(rows)


@pytest.mark.parametrize("factor", [2.0, 3.3])
@pytest.mark.parametrize("kind", ["three cycles", "posture and texture"])
def test_retime_stays_inside_the_input_range(factor, kind):
    # Eq. (3) plays the input's waveforms at the input's amplitudes: the
    # output of a harmonic signal cannot leave the range the input covered.
    # (Each partial's own phase drift, the ends' extrapolated envelopes and
    # the residual's edge errors took it 7–50 % out on these.)
    if kind == "three cycles":
        x = _gait(330)
    else:
        x = _gait(600, texture=0.2, posture=1.0)
    n = x.shape[1]
    y = retime_harmonic(x, fps=FPS, n_frames_out=int(round(factor * n)))
    lo, hi = x.min(axis=1), x.max(axis=1)
    excess = np.maximum(y.max(axis=1) - hi, lo - y.min(axis=1)) / (hi - lo)
    assert excess.max() <= 0.01


def test_retime_of_a_pure_sine_stays_inside_its_range():
    # The residual's edge error of a decomposition is no excuse: a sine
    # retimed ×3.3 stays within ±1 (it left it by 6 % when the residual of
    # frame 0 was spread over the first cycles).
    x = np.sin(2 * np.pi * np.arange(600) / 37.3)[None]
    for factor in (2.0, 3.3):
        y = retime_harmonic(x, fps=FPS, n_frames_out=int(round(factor * 600)), period_frames=37.3)
        assert np.abs(y).max() <= 1.0 + 1e-3


@pytest.mark.parametrize("factor", [2.0, 3.3])
def test_retime_keeps_each_channels_amplitude(factor):
    # Output std / input std per channel: the envelopes are kept, not
    # lost or gained (a short clip lost up to 7 % at ×3.3). Compression of a
    # three-cycle clip is left out: half of it holds a cycle and a half, whose
    # std is not a whole cycle's.
    x = _gait(330)
    y = retime_harmonic(x, fps=FPS, n_frames_out=int(round(factor * 330)))
    ratio = y.std(axis=1) / x.std(axis=1)
    assert np.all(np.abs(ratio - 1.0) < 0.03)


@pytest.mark.parametrize("factor", [0.5, 2.0, 3.3])
def test_retime_has_no_step_and_no_kink(factor):
    # The texture moves from cycle to cycle with smoothed weights, and the
    # ends hand over to the input's own frames smoothly: no step is larger
    # than the input's, no bend sharper (compression once jumped at frame 1).
    x = _gait(900, texture=0.0)
    y = retime_harmonic(x, fps=FPS, n_frames_out=int(round(factor * 900)))
    step = np.abs(np.diff(y, axis=1)).max(axis=1) / np.abs(np.diff(x, axis=1)).max(axis=1)
    bend = np.abs(np.diff(y, 2, axis=1)).max(axis=1) / np.abs(np.diff(x, 2, axis=1)).max(axis=1)
    assert step.max() <= 1.02 and bend.max() <= 1.1


def test_retime_keeps_the_waveform_of_each_cycle():
    # Harmonics keep their phases relative to the fundamental: a cycle of
    # the output (away from the ends) is a cycle of the input, not the same
    # partials slid against each other.
    x = _gait(330, texture=0.0, n_channels=3)
    y = retime_harmonic(x, fps=FPS, n_frames_out=1089)
    p = int(round(FPS / 1.1))
    for c in range(3):
        for start in (300, 500, 700):
            seg = y[c, start : start + p]
            best = max(np.corrcoef(seg, x[c, s : s + p])[0, 1] for s in range(0, 330 - p))
            assert best > 0.99


def test_retime_uses_the_stride_when_given_a_step():
    # A run whose left and right steps differ: the stride (P) repeats, the
    # step (P/2) does not. Told the step, the retime keeps the stride.
    n, stride = 720, 96.0
    t = np.arange(n)
    ph = 2 * np.pi * t / stride
    x = np.stack([np.cos(2 * ph) + 0.5 * np.cos(ph), np.sin(2 * ph + 0.3) - 0.6 * np.sin(ph)])
    y = retime_harmonic(x, fps=FPS, n_frames_out=1440, period_frames=stride / 2)
    lag = int(stride)
    for row in y:
        # one stride later the output repeats itself, as the input does
        # (modelled on the step, the left/right difference is texture,
        # shuffled cycle by cycle: 0.75–0.80 here)
        a, b = row[:-lag] - row[:-lag].mean(), row[lag:] - row[lag:].mean()
        assert np.dot(a, b) / np.sqrt(np.dot(a, a) * np.dot(b, b)) > 0.99


@pytest.mark.parametrize("factor", [2.0, 3.3])
def test_retime_loop_keeps_each_channels_amplitude(factor):
    # The loop plays whole cycles of a span of the input (the one whose ends
    # match best), so each channel keeps an amplitude the input has, within
    # its ±20 % swell, and never more than the input's largest: a closing
    # ramp over the whole loop once carried the envelope change of the ends'
    # periods into every cycle (+12–17 % std on this swell).
    x = _gait(600, texture=0.0)
    y = retime_harmonic(x, fps=FPS, n_frames_out=int(round(factor * 600)), loop=True)
    # frame 0 is (to the weights' smoothing across the seam) an input frame
    assert (np.abs(x - y[:, :1]).max(axis=0) / np.ptp(x, axis=1).max()).min() < 0.01
    ratio = y.std(axis=1) / x.std(axis=1)
    assert np.all((ratio > 0.8) & (ratio < 1.05))
    assert np.all(np.ptp(y, axis=1) <= 1.02 * np.ptp(x, axis=1))


def test_retime_loop_keeps_a_rates_mean():
    # A rate (the root's turning, pose_signals) that is steady: the loop keeps
    # its mean, or the integrated heading turns off. One whose level drifts is
    # looped over the span of its cycles whose ends match best, and keeps that
    # span's mean, inside the clip's range of cycle means (the poses shown are
    # that span's, so its turning is theirs).
    n = 720
    t = np.arange(n) / FPS
    wave = 5.0 * np.sin(2 * np.pi * 1.1 * t) + 0.5 * np.sin(2 * np.pi * 3.3 * t + 1.0)
    for drift in (0.0, 4.0):
        rate = 20.0 + wave + drift * t / t[-1]
        for n_out in (540, 1080, 2376):
            y = retime_harmonic(rate[None], fps=FPS, n_frames_out=n_out, loop=True, carry_drift=False)[0]
            if drift == 0.0:
                assert abs(y.mean() - 20.0) < 0.1, n_out  # whole cycles: the level
            else:
                assert 20.0 - 0.1 < y.mean() < 24.0 + 0.1, n_out
            assert np.abs(rate - y[0]).min() < 0.01 * np.ptp(rate)  # frame 0: an input frame
            assert abs(y[-1] - y[0]) <= 1.05 * np.abs(np.diff(y)).max()
