"""The whole-clip seam test: is a clip itself one loopable cycle?

A game asset ("run cycle, 0.8 s, looping") holds one period, which the
autocorrelation cannot see (it needs two). Such a clip's end meets its start:
:func:`_seam_cycle` scores the step and the velocity change across the seam,
the motion near it and the share of low harmonics; :func:`loop_cycle` returns
the one cycle as a periodic signal (root travel removed per cycle). Arrays are
(n_channels, n_frames). See ``docs/notes/cycles.md``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, NamedTuple, Sequence

import numpy as np

from .autocorrelation import CYCLIC_CONFIDENCE, _channel_meta, _Estimate, _json_float, _readonly
from .cycle_weights import _median, _upper_decile, _weights
from .errors import MotionValidationError, ParameterError

__all__ = ["CYCLE_CLOSURE", "SEAM_CONFIDENCE", "SeamCycle", "cycle_closure", "cycle_closures", "loop_cycle"]


@dataclass(frozen=True)
class SeamCycle:
    """The whole-clip seam test: is the clip itself one loopable cycle?

    A game asset ("run cycle, looping") holds exactly one cycle, which the
    autocorrelation cannot see (it needs two). Such a clip's end meets its
    start: the step from its last frame to its first is an ordinary step, with
    an ordinary velocity change across it. See :func:`detect_cycles`.

    Attributes
    ----------
    period_frames : int, the loop's length: ``n_frames − 1`` when the last frame
        repeats the first (``convention="first_equals_last"``), else ``n_frames``
        (``"wraps"``: the last frame is one step before the first)
    convention : str
    step_ratio : float, the skeleton's (weighted, per-channel normalised) seam
        step over the 90th percentile of its ordinary steps (≤ 1 typical)
    velocity_ratio : float, the same for the velocity change across the seam
        (second differences; a kink makes it large)
    activity : float, the motion near the seam over the clip's mean motion
        (a rest-to-rest gesture, a jump or a punch, is still at its ends: ≈ 0)
    harmonic_fraction : float in [0, 1], the share of the circular spectrum in
        its first harmonics 1 … min(6, max(2, P // 4)) (a cycle is a few
        harmonics of its fundamental; noise, keyframe jumps or a whole dance
        routine are not)
    repeat_correlation : float, the largest circular autocorrelation at a lag
        ``P / k`` (k = 2, 3, 4): near 1 when the clip holds k repeats (then the
        fundamental is ``P / k``, not the whole clip)
    confidence : float in [0, 1], how well the seam matches (the product of
        the step, velocity, activity and harmonic scores)
    accepted : bool, the seam gave the reported fundamental
    reason : str, why (or why not)
    """

    period_frames: int
    convention: str
    step_ratio: float
    velocity_ratio: float
    activity: float
    harmonic_fraction: float
    repeat_correlation: float
    confidence: float
    accepted: bool
    reason: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "period_frames": int(self.period_frames),
            "convention": self.convention,
            "step_ratio": _json_float(self.step_ratio),
            "velocity_ratio": _json_float(self.velocity_ratio),
            "activity": _json_float(self.activity),
            "harmonic_fraction": _json_float(self.harmonic_fraction),
            "repeat_correlation": _json_float(self.repeat_correlation),
            "confidence": float(self.confidence),
            "accepted": bool(self.accepted),
            "reason": self.reason,
        }


SEAM_CONFIDENCE = 0.8
# A circular autocorrelation this high at P/k: the clip holds k repeats.
_SEAM_REPEAT = 0.8
# Seam not considered when the autocorrelation already sees this many cycles.
_SEAM_MAX_AC_CYCLES = 2.5
# Channels moving less than this share of their kind's largest do not count in the seam test.
_SEAM_STATIC = 0.02
# A cycle is a few harmonics of its fundamental: the share of the first ones.
_SEAM_HARMONICS = 6
# Repeats k looked for within the clip (lags P/2 … P/k).
_SEAM_MAX_REPEATS = 4
# A seam step within about 10% of the steps beside it (|log ratio|): no other
# convention is tried.
_SEAM_CONTINUOUS = 0.1
# Shortest clip given a seam test.
_SEAM_MIN_FRAMES = 8
# The last frame repeats the first when the skeleton's step from it to the
# first is below this share of its median ordinary step.
_SEAM_DUPLICATE = 0.2


def _root_position_rows(data: np.ndarray, names: Sequence[str]) -> np.ndarray:
    """Position rows of the first joint (channel order) whose positions move:
    the root's travel (read-only)."""
    for i, rows in _channel_meta(tuple(names)).position_joints:
        row = data[i]
        if row.max() > row.min():
            return rows
    return np.zeros(0, dtype=np.intp)


def loop_cycle(
    data: object, period_frames: int, *, travel_rows: Sequence[int] | np.ndarray = (),
    close_seam: bool = False, return_drift: bool = False,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """The one cycle of a clip that is itself one loop, as a periodic signal.

    Parameters
    ----------
    data : array_like [shape=(n_channels, n_frames)], continuous signals
        (rotations unwrapped)
    period_frames : int, ``n_frames − 1`` (the last frame repeats the first) or
        ``n_frames`` (the frame after the last is the first):
        :attr:`SeamCycle.period_frames`
    travel_rows : rows that advance by ``D`` per cycle (the root's travel, or
        what is left of it once a trend line is removed). ``D`` is
        ``x[n−1] − x[0]`` for ``period_frames = n − 1``; for ``n`` the frame
        after the last is not in the clip, and ``D`` puts the step across the
        seam where the steps beside it lead (the cubic through two steps on
        each side). ``D·t/P`` is removed from
        those rows; other rows keep their values (a loop returns to its start
        angle). (A least-squares line through one cycle is no substitute: the
        oscillation tilts it, by about ``6A/(πP)`` per frame for a sine of
        amplitude ``A``.)
    close_seam : bool, also make the step across the seam continuous: each
        row's excess seam step ``e`` (the step from the cycle's last frame to its
        first, minus the one the steps beside it lead to: a game loop's slight
        kink) beyond what that prediction misses at ordinary frames (so a loop
        as smooth at its seam as elsewhere is hardly touched) is taken up by the
        frames near the seam, half on each side (:func:`_seam_bump`): the
        frames a quarter cycle or more from it are kept, none moves by more than
        ``e/2`` (about half a step). Without it, a kinked asset repeats its kink
        at every cycle.
    return_drift : bool, also return ``D``

    Returns
    -------
    cycle : np.ndarray [shape=(n_channels, period_frames)], float64, a new array:
        frames 0 … P−1 of the clip, so that ``cycle[:, t % P]`` (plus ``D·t/P`` on
        the travel rows) continues the clip seamlessly past its end
    drift : np.ndarray [shape=(n_channels,)], ``D`` per cycle (0 off the travel
        rows); only with ``return_drift=True``
    """
    x = np.asarray(data, dtype=np.float64)
    if x.ndim != 2:
        raise MotionValidationError(
            f"data must have shape (n_channels, n_frames), got {x.shape}", field="data")
    n = x.shape[1]
    if isinstance(period_frames, bool) or int(period_frames) != period_frames or \
            int(period_frames) not in (n - 1, n) or int(period_frames) < 2:
        raise ParameterError(
            f"period_frames must be n_frames − 1 or n_frames ({n - 1} or {n}), got {period_frames!r}",
            parameter="period_frames")
    rows = np.asarray(travel_rows, dtype=np.intp).reshape(-1)
    if rows.size and (rows.min() < -x.shape[0] or rows.max() >= x.shape[0]):
        raise ParameterError(f"travel_rows out of range for {x.shape[0]} channels: {rows}",
                             parameter="travel_rows")
    cycle, drift = _one_cycle(x, rows, int(period_frames))
    p = int(period_frames)
    if close_seam and p >= 3:
        excess = (cycle[:, 0] - cycle[:, p - 1]) - _step_across(cycle, p)
        if p >= 8:
            # Only what exceeds the predictor's miss at ordinary frames: a loop
            # already as smooth at its seam as elsewhere is left exactly as it is.
            steps = np.diff(cycle, axis=1, append=cycle[:, :1])  # circular; [-1] is the seam
            predicted = (4.0 * (np.roll(steps, 1, axis=1) + np.roll(steps, -1, axis=1))
                         - (np.roll(steps, 2, axis=1) + np.roll(steps, -2, axis=1))) / 6.0
            miss = np.abs(steps - predicted)[:, 2 : p - 3]  # stencils clear of the seam
            excess = np.sign(excess) * np.maximum(0.0, np.abs(excess) - miss.max(axis=1))
        cycle += excess[:, None] * _seam_bump(p)[None, :]
    return (cycle, drift) if return_drift else cycle


# The seam's excess step is taken up within this share of the cycle on each side of it.
_SEAM_SPREAD = 0.25


def _seam_bump(p: int) -> np.ndarray:
    """[shape=(p,)] the offsets, per unit of excess seam step, that close a
    cycle's seam: ``+½`` just before it, ``−½`` just after, fading (C¹
    smoothstep) to 0 over ``_SEAM_SPREAD·p`` frames on each side; the rest of
    the cycle is untouched. A ramp over the whole cycle (``+ e·t/P``) also
    closes it, but moves every pose, the last ones by the whole ``e``: the
    one-cycle run's loop left the input's range by 3% of it."""
    t = np.arange(p)
    w = max(1.0, _SEAM_SPREAD * p)
    d = np.where(t < p / 2, t + 0.5, t - p + 0.5)  # signed distance from the seam (at −½)
    a = np.minimum(np.abs(d) / w, 1.0)
    return -0.5 * np.sign(d) * (1.0 - a * a * (3.0 - 2.0 * a))


def _step_across(c: np.ndarray, p: int) -> np.ndarray:
    """The step expected from frame p−1 of ``c`` to frame p (the loop's frame 0),
    from the steps beside it: the cubic through the two steps on each side
    (error of the order of the 5th difference) when there are enough frames,
    else their mean."""
    before1 = c[:, p - 1] - c[:, p - 2]
    after1 = c[:, 1] - c[:, 0]
    if p < 6 or c.shape[1] < 3:
        return 0.5 * (before1 + after1)
    before2 = c[:, p - 2] - c[:, p - 3]
    after2 = c[:, 2] - c[:, 1]
    return (4.0 * (before1 + after1) - (before2 + after2)) / 6.0


def _one_cycle(x: np.ndarray, root: np.ndarray, period: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`loop_cycle` without the checks: (cycle, drift per cycle)."""
    y = np.array(x[:, :period], dtype=np.float64)
    drift = np.zeros(x.shape[0])
    if root.size and x.shape[1] >= 2:
        n = x.shape[1]
        r = x[root]
        d = r[:, n - 1] - r[:, 0]
        if period == n:
            d = d + _step_across(r, n)
        y[root] -= d[:, None] * (np.arange(period) / period)[None, :]
        drift[root] = d
    return y, drift


def _seam_weights(spread: np.ndarray, names: tuple[str, ...], energy: np.ndarray) -> np.ndarray:
    """Channel weights of the seam test: :func:`_weights` without the periodicity
    factor (it is measured on lags a one-cycle clip cannot show), and without
    the channels that hardly move (below _SEAM_STATIC of their kind's largest
    spread: a static offset's rounding noise, a finger at rest), which would
    otherwise weigh as much as the legs once the cap at the 75th percentile
    of a kind made up mostly of them is applied."""
    return _weights(spread, names, energy, None, static=_SEAM_STATIC)


def _seam_applicable(n: int, est: _Estimate, *, min_lag: float, max_lag: float | None) -> bool:
    if n < _SEAM_MIN_FRAMES or n - 1 < min_lag or (max_lag is not None and max_lag < n - 1):
        return False
    # An autocorrelation that sees several cycles: a multi-cycle clip.
    return not (est.confidence >= CYCLIC_CONFIDENCE and math.isfinite(est.period_frames)
                and (n - 1) / est.period_frames >= _SEAM_MAX_AC_CYCLES)


def _normalised(y: np.ndarray, wy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Rows of ``y`` (a fresh array, changed in place) with their mean removed
    and scaled to RMS 1, their weights summing to 1, and which rows are kept;
    None when no row is.

    A flat or weightless row is not gathered out but set to 0 with weight 0:
    every later use is a weighted sum over rows, which it then leaves out, and
    the usual clip (every row kept) pays for no gather.
    """
    n = y.shape[1]
    y -= y.mean(axis=1, keepdims=True)
    rms = np.sqrt(np.einsum("ij,ij->i", y, y) / n)
    # Flat: rms ≤ 1e-12·(max|y| + 1). As max|y| ≤ √n·rms, a row with
    # rms > 2e-12 is not flat whatever its maximum (for any n below 10^22):
    # max|y| (a pass over the rows) is needed only when some row is that small.
    flat = rms <= 2e-12
    if flat.any():
        flat = rms <= 1e-12 * (np.abs(y).max(axis=1) + 1.0)
    kept = ~flat & (wy > 0)
    if kept.all():  # the usual case
        y /= rms[:, None]
        return y, wy / wy.sum(), kept
    if not kept.any():
        return None
    y /= np.where(kept, rms, 1.0)[:, None]
    y[~kept] = 0.0
    wy = np.where(kept, wy, 0.0)
    return y, wy / wy.sum(), kept


class _SeamLoop(NamedTuple):
    """A candidate loop ``x[:, :period]`` (root travel removed) as the seam test reads it."""

    period: int
    u: np.ndarray  # rows normalised (:func:`_normalised`)
    wu: np.ndarray  # their weights, summing to 1 (0 off ``kept``)
    kept: np.ndarray  # bool: rows neither flat nor weightless
    dy: np.ndarray  # circular steps: dy[:, -1] is the seam step (last frame → first)
    dy2: np.ndarray  # dy ** 2


def _seam_loop(x: np.ndarray, root: np.ndarray, w: np.ndarray, period: int) -> _SeamLoop | None:
    """The loop of ``period`` frames, normalised, and its circular steps; None
    when it is too short or nothing in it moves."""
    if period < 4:
        return None
    normed = _normalised(_one_cycle(x, root, period)[0], w)
    if normed is None:
        return None
    u, wu, kept = normed
    dy = _circular_steps(u, forward=True)
    return _SeamLoop(period, u, wu, kept, dy, np.square(dy))


def _circular_steps(u: np.ndarray, *, forward: bool) -> np.ndarray:
    """Circular first differences of each row of ``u`` (2-D): forward,
    ``u[:, j+1] − u[:, j]`` with the last column wrapping to the first
    (``np.diff(u, append=u[:, :1])``), or backward, ``u[:, j] − u[:, j−1]``
    with the first wrapping to the last (``np.diff(u, prepend=u[:, -1:])``).

    The same subtractions, on the flattened rows: one long subtraction costs
    a third of a loop over short rows; the wrapped column, which that took
    across the ends of rows, is then set.
    """
    u = np.ascontiguousarray(u)
    out = np.empty(u.shape)
    flat, flat_out = u.reshape(-1), out.reshape(-1)
    if forward:
        np.subtract(flat[1:], flat[:-1], out=flat_out[:-1])
        np.subtract(u[:, 0], u[:, -1], out=out[:, -1])
    else:
        np.subtract(flat[1:], flat[:-1], out=flat_out[1:])
        np.subtract(u[:, 0], u[:, -1], out=out[:, 0])
    return out


@functools.lru_cache(maxsize=64)
def _repeat_cosines(n_harmonics: int, k: int) -> np.ndarray:
    """cos(2π·h/k) for harmonics h < n_harmonics (read-only; they depend on the sizes alone)."""
    return _readonly(np.cos(2 * np.pi * np.arange(n_harmonics) / k))


def _seam_features(
    loop: _SeamLoop, min_lag: float
) -> tuple[int, float, float, float, float, dict[int, float], float, float]:
    """The seam test of ``loop``: (period, step_ratio, velocity_ratio, activity,
    harmonic_fraction, repeats {k: correlation at P/k}, confidence,
    continuity). ``continuity`` is ``|log(seam step / mean of the two steps
    beside it)|``: 0 for a seam step like its neighbours, large for a
    one-frame stop or a double step."""
    period, u, wu = loop.period, loop.u, loop.wu
    # d2[:, 0] and d2[:, -1] are the velocity changes across the seam.
    d2 = _circular_steps(loop.dy, forward=False)
    g = np.sqrt(wu @ loop.dy2)
    g2 = np.sqrt(wu @ np.square(d2, out=d2))
    ref_step = _upper_decile(g[:-1])
    ref_acc = _upper_decile(g2[1:-1])
    step_ratio = float(g[-1] / ref_step) if ref_step > 0 else math.inf
    velocity_ratio = float(max(g2[0], g2[-1]) / ref_acc) if ref_acc > 0 else math.inf
    h = max(2, period // 8)
    near = np.concatenate([g[period - 1 - h :], g[:h]])
    g_mean = g.mean()
    activity = float(near.mean() / g_mean) if g_mean > 0 else 0.0
    power = np.abs(np.fft.rfft(u, axis=1))
    power *= power
    power[:, 1 : (period + 1) // 2] *= 2.0  # both signs of each harmonic (not DC, Nyquist)
    power /= np.maximum(power.sum(axis=1, keepdims=True), 1e-300)
    spectrum = wu @ power  # weighted share of each harmonic, sums to 1
    k_low = min(_SEAM_HARMONICS, max(2, period // 4))
    harmonic_fraction = float(spectrum[1 : k_low + 1].sum())
    # The circular autocorrelation at lag P/k is Σ_h share_h·cos(2πh/k).
    # Only a few repeats: more would show in the autocorrelation (and at short
    # lags a smooth signal correlates highly without repeating).
    ks = range(2, int(min(_SEAM_MAX_REPEATS, period // max(min_lag, 2.0))) + 1)
    repeats = {k: float(spectrum @ _repeat_cosines(spectrum.size, k)) for k in ks}
    confidence = (
        _clip01(2.0 - step_ratio)
        * _clip01((4.0 - velocity_ratio) / 2.0)
        * _clip01((activity - 0.2) / 0.3)
        * _clip01((harmonic_fraction - 0.6) / 0.25)
    )
    beside = 0.5 * (g[-2] + g[0])
    tiny = 1e-9 * (float(g.max()) + 1e-300)
    continuity = abs(math.log((float(g[-1]) + tiny) / (float(beside) + tiny)))
    return (period, step_ratio, velocity_ratio, activity, harmonic_fraction, repeats, confidence,
            continuity)


def _seam_cycle(
    x: np.ndarray, names: Sequence[str], weights: np.ndarray, est: _Estimate, *,
    min_lag: float, max_lag: float | None,
) -> SeamCycle | None:
    """The whole-clip seam test (see :func:`detect_cycles`); None when not applicable.

    x: the unwrapped, not detrended channels of the group (n_channels, n_frames);
    weights: the group's channel weights (without the periodicity factor);
    est: the group's autocorrelation estimate; max_lag: an explicit longest period.
    """
    n = x.shape[1]
    if not _seam_applicable(n, est, min_lag=min_lag, max_lag=max_lag):
        return None
    active = np.flatnonzero(weights > 0)
    if active.size == 0:
        return None
    if active.size < x.shape[0]:
        x = x[active]
        w = weights[active]
        names = [names[i] for i in active]
    else:
        w = weights
    root = _root_position_rows(x, names)
    # The whole clip as a loop (P = n): the convention test below reads its
    # steps, and it is the first candidate.
    loop_n = _seam_loop(x, root, w, n)
    if loop_n is None:
        return None

    # Which convention: does the last frame repeat the first? (Root travel left
    # out: it never repeats.) A clear duplicate decides; otherwise the
    # convention whose seam step is most like its neighbours (a wrongly dropped
    # frame leaves a double step; a wrongly kept duplicate, a one-frame stop).
    # The rows other than the root's are the clip's own, normalised: their
    # steps and the step from the last frame to the first are the loop's.
    w_pose = np.where(loop_n.kept, w, 0.0)
    w_pose[root] = 0.0
    pose_total = w_pose.sum()
    if not pose_total > 0:
        return None  # only the root's travel: nothing says whether the pose loops
    pose_steps = np.sqrt((w_pose / pose_total) @ loop_n.dy2)
    steps, wrap_step = pose_steps[:-1], float(pose_steps[-1])
    median_step = _median(steps)
    if median_step > 0 and wrap_step < _SEAM_DUPLICATE * median_step:
        candidates = [n - 1]
    else:
        candidates = [n, n - 1]
    if max_lag is not None:
        candidates = [p for p in candidates if p <= max_lag]
    features = []
    for p in candidates:
        loop = loop_n if p == n else _seam_loop(x, root, w, p)
        f = None if loop is None else _seam_features(loop, min_lag)
        if f is not None:
            features.append(f)
            if f[-1] < _SEAM_CONTINUOUS:
                break  # a seam step like its neighbours: dropping a frame cannot do better
    if not features:
        return None
    # The seam step most like the steps beside it (ties: n, no frame dropped).
    return _seam_verdict(min(features, key=lambda f: f[-1]), n, est)


def _seam_verdict(features: tuple, n: int, est: _Estimate) -> SeamCycle:
    """The :class:`SeamCycle` of the chosen candidate's :func:`_seam_features`:
    accepted when its confidence reaches SEAM_CONFIDENCE and the clip does not
    repeat within itself; the reason says which."""
    period, step_ratio, velocity_ratio, activity, harmonic_fraction, repeats, confidence, _ = features
    convention = "first_equals_last" if period == n - 1 else "wraps"
    repeat = max(repeats.values(), default=-1.0)
    ac_half = est.confidence >= CYCLIC_CONFIDENCE and math.isfinite(est.period_frames)
    if confidence < SEAM_CONFIDENCE:
        accepted = False
        reason = (f"the seam does not match well enough (confidence {confidence:.2f} < "
                  f"{SEAM_CONFIDENCE}: step ×{step_ratio:.2f}, velocity change ×{velocity_ratio:.2f}, "
                  f"activity {activity:.2f}, low harmonics {harmonic_fraction:.2f})")
    elif repeat >= _SEAM_REPEAT:
        accepted = False
        reason = (f"the clip repeats within itself (circular correlation {repeat:.2f} at a "
                  "sub-multiple of its length): not one cycle")
    else:
        accepted = True
        reason = (f"the clip is one loopable cycle of {period} frames (seam confidence "
                  f"{confidence:.2f}, {convention.replace('_', ' ')})")
        if ac_half:
            k = int(round(period / est.period_frames))
            reason += (f"; the autocorrelation maximum at {est.period_frames:.2f} frames is a "
                       f"harmonic (1/{k} cycle; circular correlation there "
                       f"{repeats.get(k, float('nan')):.2f})")
    return SeamCycle(period, convention, step_ratio, velocity_ratio, activity,
                     harmonic_fraction, repeat, float(confidence), accepted, reason)


def _clip01(v: float) -> float:
    return float(min(1.0, max(0.0, v)))


# A candidate cycle comes back: the mean squared distance from its end to its
# start at most this share of the mean squared distance between two of its
# poses (twice their variance). A part of a stride, whose end is its farthest
# pose from its start, reads at least 1.13 on the corpus (45 candidates in
# 0.1–0.9 strides of the CMU, circle, PFNN NewCaptures10 and Flat04 and Xia
# walks); real cycles at most 0.84 (54: whole clips, the Xia runs, excerpts of
# 1.05–2.5 strides): bench/fragment_closure.py.
CYCLE_CLOSURE = 1.0


def cycle_closure(features: np.ndarray, start: int, period: int, *, window: int = 0) -> float:
    """How far the cycle of ``period`` frames from ``start`` comes back to its start.

    features : np.ndarray [shape=(c, n_frames)], the rows compared (a pose
        per column; in one unit, e.g. joint rotations about their means)
    start, period : int, the candidate cycle is frames ``start … start + period − 1``
    window : int ≥ 0, frames each side of ``start`` whose lag-``period``
        distances are averaged (the pose and its motion, as a seam test reads
        them); offsets whose later frame falls past the clip are left out

    Returns the mean squared distance between frames ``t`` and ``t + period``
    (``t`` within ``window`` of ``start``) over the mean squared distance
    between two frames of the cycle (twice the rows' summed variance over it):
    near 0 for a cycle, about 1 when its end is as far from its start as two
    of its poses are on average, and above 1 for a part of a stride (its end the
    farthest pose from its start: 1.13–6.1 on the corpus, bench/fragment_closure.py). Where no ``t + period`` is in the clip (a
    clip that is one cycle of ``n_frames`` frames, its last frame one step
    before its first), the last frame is compared with ``start``. ``inf`` when
    nothing moves within the cycle.
    """
    f = np.asarray(features, dtype=np.float64)
    return float(cycle_closures(f[None], start, period, window=window)[0])


def cycle_closures(windows: np.ndarray, start: int, period: int, *, window: int = 0) -> np.ndarray:
    """:func:`cycle_closure` of each of k feature arrays of one shape at once.

    windows : np.ndarray [shape=(k, c, n_frames)], k arrays of the rows compared
        (e.g. k stretches of one clip, each from a candidate cycle's start)
    start, period, window : as for :func:`cycle_closure`, the same for all k

    Returns np.ndarray [shape=(k,)], each array's :func:`cycle_closure`, the
    same floats (``cycle_closure`` is this with k = 1).
    """
    f = np.asarray(windows, dtype=np.float64)
    n = f.shape[2]
    t = np.arange(max(0, start - window), min(start + window, n - 1 - period) + 1)
    if t.size:
        d = f[:, :, t + period] - f[:, :, t]
    else:
        d = f[:, :, n - 1 : n] - f[:, :, start : start + 1]
    spread = 2.0 * f[:, :, start : start + period].var(axis=2).sum(axis=1)
    seam = np.einsum("kij,kij->k", d, d) / d.shape[2]
    out = np.full(f.shape[0], math.inf)
    return np.divide(seam, spread, out=out, where=spread > 0)

