"""Harmonic decomposition of motion paths (paper §4.2, eqs. (1)–(2)) and
harmonic retiming (paper §5.1.1, eq. (3)): the public entry points.

f(t) = trend(t) + Σ_k a_k(t) cos φ_k(t) + noise(t)            (eq. (2))

``decompose_harmonics`` runs the stages: a coarse period per group
(:func:`motioncore.detect_cycles`, else :mod:`motioncore.harmonic_ridge`'s
autocorrelation), the fundamental ridge f0(t)
(:mod:`motioncore.harmonic_ridge`), the local fit of the envelopes with a
phase refinement (:mod:`motioncore.harmonic_fit`), and the result
(:mod:`motioncore.harmonic_model`). ``retime_harmonic`` applies eq. (3)
(:mod:`motioncore.harmonic_retime`). How and why: docs/notes/harmonics.md.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from scipy import ndimage
from scipy.interpolate import CubicSpline

from .cycles import CycleAnalysis, detect_cycles
from .errors import ParameterError
from .phrase import repeat_lag
from .harmonic_fit import _fit_span, _local_fit, _phase_correction
from .harmonic_model import (
    _NYQUIST_GUARD,
    HarmonicDecomposition,
    PhaseRelation,
    _cumtrapz,
    _extend,
    _interp_frames,
    _phase_relations,
    _resolve_groups,
    channel_index,
    partial_sum,
    read_input,
    synthesize,
    unwrap_rotation_channels,
)
from .harmonic_retime import (HarmonicClock, HarmonicLayout, _effective_phase, _steady_velocity, _stride_or_step,
                               phase_from_marks, retime_on_clock)
from .harmonic_ridge import (
    _BAND_HI,
    _BAND_LO,
    _F0_MAX_HZ,
    _F0_MIN_HZ,
    _analysis_signals,
    _fundamental_track,
    _local_period_frames,
    _window_sigma_frames,
)

__all__ = [
    "HarmonicDecomposition",
    "PhaseRelation",
    "decompose_harmonics",
    "synthesize",
    "retime_harmonic",
    "harmonic_clock",
    "channel_index",
    "partial_sum",
    "read_input",
    "unwrap_rotation_channels",
    "fundamental_period_frames",
]

_METHODS = ("stft", "gabor")


# --------------------------------------------------------------------------
# coarse period
# --------------------------------------------------------------------------
def _cycles_period_frames(x: np.ndarray, fps: float, analysis: CycleAnalysis | None = None) -> float | None:
    """The whole-clip period of :func:`motioncore.detect_cycles` (frames), or
    None when it finds none. Its errors propagate. ``analysis``: that call's
    answer when the caller has it (the track does not change the period)."""
    if analysis is None:
        analysis = detect_cycles(x, fps=fps, track=False, per_channel=False)
    period = float(analysis.period_frames)
    return period if math.isfinite(period) and period > 0 else None


def fundamental_period_frames(x: np.ndarray, fps: float) -> float:
    """One fundamental cycle of the rows of x [shape=(n_channels, n_frames)] taken
    together (frames): :func:`motioncore.detect_cycles`' period, or, when it
    finds none, the ridge's coarse estimate (:func:`_local_period_frames`)."""
    p = _cycles_period_frames(x, fps)
    return _local_period_frames(x, fps) if p is None else p



# the decomposition
# --------------------------------------------------------------------------
def decompose_harmonics(
    data_or_motion: object,
    *,
    fps: float | None = None,
    method: str = "stft",
    n_partials: int = 6,
    fundamental_hz: float | None = None,
    channels: Sequence[str | int] | None = None,
    groups: object = None,
    unwrap: bool = True,
    refine: bool = True,
    slow_removed: bool = False,
    period_track: np.ndarray | None = None,
) -> HarmonicDecomposition:
    """Decompose motion paths into partials, trend and texture (eq. (2)).

    Parameters
    ----------
    data_or_motion : Motion, or array_like [shape=(n_channels, n_frames)]
    fps : frames per second (required for an array; checked against a motion)
    method : ``"stft"`` (windowed Fourier ridges) or ``"gabor"`` (Morlet
        wavelet ridges) — the picture the fundamental ridge is read from;
        with a ``period_track`` the ridge is always the Gabor one (constant Q,
        :mod:`motioncore.harmonic_ridge`), and the result's ``method`` says
        ``"gabor"`` whatever was asked
    n_partials : K ≥ 1, partials per channel (those above 0.9·Nyquist stay 0)
    fundamental_hz : a starting f0 in Hz (0.3–10 typical); else estimated
    channels : names or indices to decompose (default: all)
    groups : None or ``"all"`` — one fundamental phase Φ(t) shared by all
        the channels (the motion's cycle, as the paper's cycle detection and
        the LCT use it; partial k is then the k-th harmonic of the gait for
        every channel); ``"each"`` — every channel has its own fundamental; a
        mapping name → channels, or a list of channel lists — each group
        shares its own Φ(t) (ungrouped channels stand alone) and the phase
        relations between the named groups are reported
    unwrap : make rotation channels (names ending in "rotation") continuous
        first; the decomposition, and its synthesis, are of the unwrapped data
    refine : fold the envelopes' common phase drift back into Φ (two rounds);
        False keeps the raw ridge
    slow_removed : read the ridge off the rows less their slow part (a
        Gaussian smoothing of std half the coarse period): for rows whose
        posture or turning drifts over many cycles (:func:`retime_harmonic`'s
        pose signals), whose drift otherwise pulls the ridge to long periods
    period_track : a local coarse period [shape=(n_frames,), frames] for a clip
        whose pace changes (:func:`pace_track`): the ridge's band moves with it
        (one group only; None: the band around one period)

    Returns
    -------
    HarmonicDecomposition (arrays (C, K, N) and (C, N); see its docstring)
    """
    data, fps, names = read_input(data_or_motion, fps)
    n_partials = _check_decompose_args(method, n_partials, fundamental_hz, fps, data.shape[1])
    selected = _selected_channels(channels, names)
    group_list = _resolve_groups(groups, selected, names)
    x = data[selected]
    if unwrap:
        x = unwrap_rotation_channels(x, [names[i] for i in selected])
    channel_group = np.zeros(x.shape[0], dtype=np.int64)
    for g, (_, idx) in enumerate(group_list):
        channel_group[idx] = g

    # 1-2: coarse period and fundamental ridge per group.
    centre = _checked_track(period_track, len(group_list), x.shape[1])
    periods, f0, source, pc_rows, pc_of = _fundamentals(x, group_list, fps, fundamental_hz, method,
                                                        slow_removed, centre)
    # 3: local least squares on a grid of 1/8 cycle, with phase refinement.
    fit = _refined_fit(x, channel_group, periods, f0, pc_rows, pc_of, fps, n_partials, 2 if refine else 1,
                       centre)
    # 4: the grid's envelopes on every frame, and what they leave.
    ran = "gabor" if centre is not None else method  # (the paced ridge is read off the Gabor picture)
    return _decomposition(x, fit, channel_group, group_list, groups, fps, ran, source,
                          tuple(names[i] for i in selected), tuple(selected))


def _selected_channels(channels: Sequence[str | int] | None, names: tuple[str, ...]) -> list[int]:
    """The row of each channel asked for (names or indices; None: all of them)."""
    selected = list(range(len(names))) if channels is None else [channel_index(c, names) for c in channels]
    if not selected:
        raise ParameterError("channels selects nothing", parameter="channels")
    if len(set(selected)) != len(selected):
        raise ParameterError(f"channels lists a channel twice: {channels!r}", parameter="channels")
    return selected


def _decomposition(
    x: np.ndarray, fit: tuple, channel_group: np.ndarray, group_list: list[tuple[str, list[int]]],
    groups: object, fps: float, method: str, source: str,
    channels: tuple[str, ...], source_channels: tuple[int, ...],
) -> HarmonicDecomposition:
    """The result from :func:`_refined_fit`'s grid: a_k, φ_k and the trend on
    every frame (C, K, N) and (C, N), the residual, the explained variance and
    the phase relations between the groups; every array read-only."""
    f0, phase, grid, half_g, hop, trend_g, env_g = fit
    n = x.shape[1]
    trend = _interp_frames(grid, trend_g, np.arange(n, dtype=np.float64))
    amp_g = np.abs(env_g)
    theta_g = np.unwrap(np.angle(env_g), axis=-1)
    amplitudes, phases, partial_total = _on_frames(amp_g, theta_g, grid, f0, phase, channel_group, fps)
    residual = x - trend - partial_total
    explained = _explained_variance(x, trend, residual)
    offsets = np.angle((env_g * np.abs(env_g)).sum(axis=-1))
    on_grid = np.minimum(grid, n - 1)
    relations = _phase_relations(group_list, groups, env_g, phase[:, on_grid], f0[:, on_grid], x, channel_group)
    for arr in (amplitudes, phases, trend, residual, explained, f0, phase, offsets, channel_group, grid, theta_g, amp_g):
        arr.setflags(write=False)
    return HarmonicDecomposition(
        amplitudes=amplitudes,
        _grid=grid,
        _theta_grid=theta_g,
        _amp_grid=amp_g,
        _span_frames=np.stack(_fit_span(half_g, hop, n, grid.size), axis=-1) * hop,
        phases=phases,
        trend=trend,
        residual=residual,
        explained_variance=explained,
        fundamental_hz=f0,
        fundamental_phase=phase,
        phase_offsets=offsets,
        channel_group=channel_group,
        groups=tuple((name, tuple(idx)) for name, idx in group_list),
        phase_relations=relations,
        channels=channels,
        source_channels=source_channels,
        fps=fps,
        method=method,
        period_source=source,
    )


def _explained_variance(x: np.ndarray, trend: np.ndarray, residual: np.ndarray) -> np.ndarray:
    """(C,): 1 − ‖residual‖²/‖x − trend‖², 1.0 for a channel with nothing to explain."""
    den = np.sum((x - trend) ** 2, axis=-1)
    num = np.sum(residual**2, axis=-1)
    tiny = 1e-20 * np.maximum(np.sum(x**2, axis=-1), 1e-300)
    return np.where(den > tiny, 1.0 - num / np.where(den > tiny, den, 1.0), 1.0)


def _check_decompose_args(method: object, n_partials: object, fundamental_hz: object, fps: float, n: int) -> int:
    """ParameterError for a bad method, K, clip length or starting f0; K as an int."""
    if method not in _METHODS:
        raise ParameterError(f"method must be one of {_METHODS}, got {method!r}", parameter="method")
    if isinstance(n_partials, bool) or not isinstance(n_partials, (int, np.integer)) or not 1 <= n_partials <= 64:
        raise ParameterError(f"n_partials must be an int in 1..64, got {n_partials!r}", parameter="n_partials")
    if n < 16:
        raise ParameterError(f"need at least 16 frames to decompose, got {n}", parameter="data")
    if fundamental_hz is not None:
        try:
            f_given = float(fundamental_hz)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise ParameterError(
                f"fundamental_hz must be a number, got {fundamental_hz!r}", parameter="fundamental_hz"
            ) from None
        if not math.isfinite(f_given) or not (0 < f_given < 0.5 * fps):
            raise ParameterError(
                f"fundamental_hz must be in (0, {0.5 * fps:g}) Hz, got {fundamental_hz!r}",
                parameter="fundamental_hz",
            )
        if fps / f_given > n:
            raise ParameterError(
                f"fundamental_hz={f_given:g} gives a period longer than the clip ({n} frames)",
                parameter="fundamental_hz",
            )
    return int(n_partials)


def _fundamentals(
    x: np.ndarray, group_list: list[tuple[str, list[int]]], fps: float, fundamental_hz: float | None, method: str,
    slow_removed: bool = False, centre: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, str, np.ndarray, np.ndarray]:
    """Per group: the coarse period (frames, (G,)) and the ridge f0(t) (Hz, (G, N)).

    Also the period source ("given", "cycles", "local" or "cycles+local") and
    the groups' principal components (≤ 3 rows per group) with the group of
    each row, on which the phase refinement is fitted.
    """
    n = x.shape[1]
    n_groups = len(group_list)
    periods = np.zeros(n_groups)
    f0 = np.zeros((n_groups, n))
    source = "given" if fundamental_hz is not None else "local"
    sources = set()
    pcs: list[np.ndarray] = []  # each group's (≤ 3) principal components
    pc_group: list[int] = []
    for g, (_, idx) in enumerate(group_list):
        block = x[idx]
        if fundamental_hz is not None:
            p = fps / float(fundamental_hz)
        else:
            p = _cycles_period_frames(block, fps)
            if p is None:
                p = _local_period_frames(block, fps)
                sources.add("local")
            else:
                sources.add("cycles")
        # Motion lives between 0.3 and 10 Hz; a detector's answer outside
        # (a near-static group's jitter) is brought back into that band.
        p = float(np.clip(p, max(4.0, fps / _F0_MAX_HZ), max(4.0, min(float(n), fps / _F0_MIN_HZ))))
        periods[g] = p
        y = _analysis_signals(block)
        pcs.append(y)
        pc_group.extend([g] * y.shape[0])
        if not np.any(y) or _window_sigma_frames(p, n) < 0.5 * p:
            # Nothing oscillates, or the clip is under three cycles: a window
            # short enough to fit cannot tell f0 from the trend, and the
            # whole-clip autocorrelation is the better estimate (f0 constant;
            # the refinement below may still bend it).
            f0[g] = fps / p
        else:
            f0[g] = _fundamental_track(_analysis_signals(block, p) if slow_removed else y, fps, p, method,
                                       centre)
    if fundamental_hz is None:
        source = "cycles" if sources == {"cycles"} else "local" if sources == {"local"} else "cycles+local"
    return periods, f0, source, np.concatenate(pcs, axis=0), np.asarray(pc_group, dtype=np.int64)


def _refined_fit(
    x: np.ndarray, channel_group: np.ndarray, periods: np.ndarray, f0: np.ndarray,
    pc_rows: np.ndarray, pc_of: np.ndarray, fps: float, n_partials: int, rounds: int,
    centre: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int, np.ndarray, np.ndarray]:
    """The local fit (:func:`motioncore.harmonic_fit._local_fit`) on a grid of
    1/8 cycle, after ``rounds − 1`` rounds that fold the envelopes' common
    phase drift back into f0 (fitted on the principal components only: they
    carry each group's oscillation); the last round fits every channel.

    Returns f0 (G, N) Hz, Φ (G, N) rad, the grid (J,) frames, the window
    half-widths (G,) and hop (frames), trend (C, J) and envelopes (C, K, J).
    """
    n = x.shape[1]
    n_groups = periods.size
    phase = 2 * math.pi * _cumtrapz(f0) / fps  # (G, N), Φ(0) = 0
    half_g = np.maximum(1, np.round((periods - 1) / 2)).astype(np.int64)
    # One grid for all groups, fine enough for the shortest period, except
    # a period under half the median (a near-flat channel's jitter, in the
    # one-fundamental-per-channel mode), which would put every group on a
    # grid several times finer than it needs (the fit's cost is linear in it).
    hop = max(1, int(round(max(float(periods.min()), 0.5 * float(np.median(periods))) / 8)))
    n_grid = int(math.ceil((n - 1) / hop)) + 1
    grid = np.arange(n_grid) * hop  # the last grid frame is ≥ n − 1
    frames = np.arange(n, dtype=np.float64)
    ks = np.arange(1, n_partials + 1)[None, :, None]
    tscale = float(np.mean(periods))
    for r in range(rounds):
        f0_grid = _extend(f0, grid)
        valid = (ks * f0_grid[:, None, :] < _NYQUIST_GUARD * 0.5 * fps).astype(np.float64)  # (G, K, J)
        if r < rounds - 1:
            _, env_p, denv_p = _local_fit(pc_rows, phase, pc_of, half_g, valid, hop, n_grid, tscale)
            correction = _phase_correction(env_p, denv_p, pc_of, n_groups)
        else:
            trend_g, env_g, denv_g = _local_fit(x, phase, channel_group, half_g, valid, hop, n_grid, tscale)
            break
        domega = _interp_frames(grid, correction, frames)
        # Where a group barely oscillates its envelopes' drift is noise: keep
        # each correction small and f0 inside the ridge's search band, so the
        # refinement can sharpen the ridge but never leave it.
        f_c = (fps / periods)[:, None] if centre is None else fps / centre[None, :]
        step = np.clip(domega * fps / (2 * math.pi), -0.1 * f_c, 0.1 * f_c)
        f0 = np.clip(f0 + step, _BAND_LO * f_c, _BAND_HI * f_c)
        phase = 2 * math.pi * _cumtrapz(f0) / fps
    return f0, phase, grid, half_g, hop, trend_g, env_g


def _on_frames(
    amp_g: np.ndarray, theta_g: np.ndarray, grid: np.ndarray, f0: np.ndarray, phase: np.ndarray,
    channel_group: np.ndarray, fps: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The grid's amplitudes and envelope phases θ_k (C, K, J) at every frame:
    a_k (C, K, N), 0 at or above the Nyquist guard; φ_k = k·Φ + θ_k (C, K, N);
    and the partials' sum (C, N)."""
    n_ch, n_partials, _ = amp_g.shape
    n = f0.shape[1]
    n_groups = f0.shape[0]
    frames = np.arange(n, dtype=np.float64)
    ks = np.arange(1, n_partials + 1)[None, :, None]
    valid_frames = ks * f0[:, None, :] < _NYQUIST_GUARD * 0.5 * fps  # (G, K, N)
    amplitudes = np.empty((n_ch, n_partials, n))
    phases = np.empty((n_ch, n_partials, n))
    partial_total = np.empty((n_ch, n))
    # Channels in chunks: the (C, K, N) arrays are the largest here, and
    # building each chunk's amplitudes, phases and partial sum while it is in
    # cache is most of the speed on a busy machine.
    chunk = max(1, int(4e5 // (n_partials * n)))
    for c0 in range(0, n_ch, chunk):
        rows = slice(c0, min(n_ch, c0 + chunk))
        if grid.size >= 4:
            amp = CubicSpline(grid, amp_g[rows], axis=-1)(frames)
            theta = CubicSpline(grid, theta_g[rows], axis=-1)(frames)
        else:
            amp = _interp_frames(grid, amp_g[rows], frames)
            theta = _interp_frames(grid, theta_g[rows], frames)
        np.maximum(amp, 0.0, out=amp)
        amp *= valid_frames[0] if n_groups == 1 else valid_frames[channel_group[rows]]
        # φ_k = k·Φ + θ_k, built in place in the θ array
        theta += ks * (phase[None, 0] if n_groups == 1 else phase[channel_group[rows]])[:, None, :]
        amplitudes[rows] = amp
        phases[rows] = theta
        partial_total[rows] = partial_sum(amp, theta)
    return amplitudes, phases, partial_total


# --------------------------------------------------------------------------
# harmonic retiming, eq. (3)
# --------------------------------------------------------------------------
def retime_harmonic(
    data: object,
    *,
    fps: float,
    n_frames_out: int,
    period_frames: float | None = None,
    loop: bool = False,
    carry_drift: bool = True,
    cycle_starts: object = None,
    return_layout: bool = False,
) -> np.ndarray | tuple[np.ndarray, HarmonicLayout]:
    """Change the duration of motion paths by eq. (3).

    g(t) = Σ_k a_k(αt) cos(φ_k(αt)/α), α = n_frames / n_frames_out: every
    partial keeps its amplitude envelope (stretched to the new duration) and
    its instantaneous frequency (output frame j advances the phase at φ' of
    input frame u = α·j). All channels share one fundamental phase (group
    "all") so their phase coupling is kept.

    How eq. (3) is applied here: the fundamental phase Φ_eff (Φ plus the
    envelopes' common drift) is integrated at the input's instantaneous
    frequency; output frame j reads every part of the model (trend, the
    partials' envelopes with their relative phases, texture) at the same
    input instants, those whose phase is the output's, around u = α·j, so
    that each output pose is a mix of input poses in phase (a dominant
    steady drift continues at the input's velocity). A clip that repeats a
    phrase of strides reads instants a phrase apart. Loop mode plays a span
    of whole cycles whose ends match best, as a circle. The reasons and the
    measurements (``bench/retime_quality.py --section pose``) are in
    docs/notes/harmonics.md, "Harmonic retiming".

    Parameters
    ----------
    data : array_like [shape=(n_channels, n_frames)] (or a Motion)
    fps : frames per second (for a Motion, its own or None; a contradicting fps
        is a ``ParameterError``)
    n_frames_out : output length in frames (≥ 2)
    period_frames : the fundamental period in frames, when known
    loop : make a seamless loop
    carry_drift : continue a steady drift at the input's velocity (raw root
        positions and yaw); False for signals without drift by construction
        (:mod:`motioncore.pose_signals`: the root's rates, the tilt), whose slow
        trend is then read like any other (a lean that eases off over the
        clip must not be carried on past its range)
    cycle_starts : frames where successive cycles start (at least 3, increasing):
        the phase goes 2π from one to the next in place of the ridge's
    return_layout : also return what was played (:class:`HarmonicLayout`: the
        input frame the output starts on, a loop's span and cycle counts)

    Returns
    -------
    np.ndarray [shape=(n_channels, n_frames_out)], and the layout when
    ``return_layout`` is true
    """
    if isinstance(n_frames_out, bool) or not isinstance(n_frames_out, (int, np.integer)) or n_frames_out < 2:
        raise ParameterError(f"n_frames_out must be an int ≥ 2, got {n_frames_out!r}", parameter="n_frames_out")
    n_out = int(n_frames_out)
    x, fps, _ = read_input(data, fps)
    clock = _clock(x, fps, period_frames, carry_drift, cycle_starts)
    out, layout = retime_on_clock(x, clock, n_out, loop=loop)
    return (out, layout) if return_layout else out


def harmonic_clock(
    data: object,
    *,
    fps: float,
    period_frames: float | None = None,
    carry_drift: bool = True,
    cycle_starts: object = None,
) -> HarmonicClock:
    """The part of :func:`retime_harmonic` that does not depend on the output's
    length (its harmonic analysis: the fundamental phase Φ_eff, a steady drift,
    a phrase the clip repeats), for :func:`motioncore.harmonic_retime.retime_on_clock`;
    ``retime_harmonic(x, n_frames_out=m, ...)`` is ``retime_on_clock(x,
    harmonic_clock(x, ...), m, loop=...)``, bit for bit. Parameters as for
    :func:`retime_harmonic`."""
    x, fps, _ = read_input(data, fps)
    return _clock(x, fps, period_frames, carry_drift, cycle_starts)


def _clock(x: np.ndarray, fps: float, period_frames: float | None, carry_drift: bool,
           cycle_starts: object) -> HarmonicClock:
    n = x.shape[1]
    fundamental = None
    if period_frames is not None:
        try:
            p = float(period_frames)
        except (TypeError, ValueError):
            raise ParameterError(f"period_frames must be a number, got {period_frames!r}", parameter="period_frames") from None
        if not math.isfinite(p) or not 2 < p <= n:
            raise ParameterError(
                f"period_frames must be in (2, {n}] frames, got {period_frames!r}", parameter="period_frames"
            )
        fundamental = fps / _stride_or_step(x, p)
    # Rotations are retimed as given: a retime must return the caller's
    # channels, and unwrapping would shift them by multiples of 360°.
    marks = _checked_marks(cycle_starts, n)
    d = None
    if marks is None or carry_drift:
        track = pace_track(x, fps, fps / fundamental if fundamental else None)
        d = decompose_harmonics(x, fps=fps, groups="all", fundamental_hz=fundamental, unwrap=False,
                                slow_removed=True, period_track=track)
    phase = phase_from_marks(marks, n) if marks is not None else _effective_phase(d, fps)[1]
    velocity = _steady_velocity(d, x) if carry_drift and d is not None else None
    # A clip that repeats a phrase of strides (an asset's loop played twice)
    repeat = repeat_lag(x, 2 * math.pi * (n - 1) / max(phase[-1], 1e-12))
    return HarmonicClock(phase=phase, velocity=velocity, repeat_frames=repeat)


def pace_track(x: np.ndarray, fps: float, period: float | None = None) -> np.ndarray | None:
    """A local coarse period [shape=(N,), frames] of the rows of x [shape=(C, N)]
    taken together, where their pace leaves the ridge's band around one period
    (``period``, else :func:`fundamental_period_frames`); None where it does not.

    :func:`motioncore.detect_cycles`' period track, interpolated in log period
    and smoothed (a Gaussian of std its median period), so the band moves
    slowly. Used when the pace changes by more than the band's width
    (:data:`~motioncore.harmonic_ridge._BAND_HI` / ``_BAND_LO``, 2.6×) and over a
    tenth of the clip's frames have a period outside the band (PFNN Flat09:
    jog, run, walk; strides of 69–222 frames, a whole-clip period of 231;
    Flat04's jog with its stops, 60–198 against 89)."""
    n = x.shape[1]
    analysis = detect_cycles(x, fps=fps, track=True, per_channel=False)
    if period is None:
        # fundamental_period_frames' answer, from the one detect_cycles
        whole = _cycles_period_frames(x, fps, analysis)
        period = _local_period_frames(x, fps) if whole is None else whole
    pts = [(p.frame, p.period_frames) for p in analysis.track if math.isfinite(p.period_frames) and p.period_frames > 2]
    if len(pts) < 2:
        return None
    frames, periods = (np.array(v, dtype=np.float64) for v in zip(*pts))
    log_p = np.interp(np.arange(n, dtype=np.float64), frames, np.log(periods))
    centre = np.exp(ndimage.gaussian_filter1d(log_p, float(np.median(periods)), mode="nearest"))
    outside = (centre < period / _BAND_HI) | (centre > period / _BAND_LO)
    # a change of pace no one band holds; not a track that says "step" where
    # the period is the stride (a clip of 1–2 strides: the Xia runs, 53 against 105)
    changes = float(centre.max() / centre.min()) > _BAND_HI / _BAND_LO
    return centre if changes and outside.mean() > 0.1 else None


def _checked_track(track: object, n_groups: int, n: int) -> np.ndarray | None:
    if track is None:
        return None
    centre = np.asarray(track, dtype=np.float64).ravel()
    if n_groups != 1 or centre.size != n or not np.all(np.isfinite(centre)) or np.any(centre <= 2):
        raise ParameterError(f"period_track must be {n} finite periods over 2 frames, for one group",
                             parameter="period_track")
    return centre


def _checked_marks(cycle_starts: object, n: int) -> np.ndarray | None:
    if cycle_starts is None:
        return None
    marks = np.asarray(cycle_starts, dtype=np.float64).ravel()
    if (marks.size < 3 or not np.all(np.isfinite(marks)) or np.any(np.diff(marks) <= 0)
            or marks[0] < 0 or marks[-1] > n - 1):
        raise ParameterError(f"cycle_starts must be at least 3 increasing frames in [0, {n - 1}], "
                             f"got {cycle_starts!r}", parameter="cycle_starts")
    return marks
