"""Motion filters over the LCT and harmonic domains (paper §4–§6: "a whole new
family of filters"; Bruderlin & Williams' multiresolution equaliser, Unuma's
Fourier "emotion" filters, Perlin's texture).

Every filter is a pure function of ``data`` [shape=(n_channels, n_frames)]
(or a Motion) returning a new array of the same shape; the input is never
modified. Each is linear in the gains, so:

- a gain of 1 everywhere returns the input (to rounding: the transforms are
  orthogonal, the harmonic decomposition is exact by construction);
- a gain of 0 on a band removes exactly what that band holds in the chosen
  domain, of the signals filtered (below) (the LCT or DCT coefficients whose bin centre lies in the band, or
  the partials whose instantaneous frequency lies in it), nothing else.

A motion is filtered as its pose signals (:mod:`motioncore.pose_signals`, the
signals :func:`motioncore.retime` processes): each joint's rotation as the log
map about its mean rotation, the root as heading-frame velocity, height, tilt
and turning rate. A filtered joint is a filtered rotation, and the root's
filtered rates are integrated back into its heading and path. The output is
written in each joint's own Euler order, frame by frame on the branch nearest
the input's, so a filter adds no 360° jump and unit gains return the input's
values, wraps included. A bare array (no channel names) is filtered row by
row as it is.
"""

from __future__ import annotations

import math
from typing import Iterable, Mapping, Sequence

import numpy as np
from scipy import fft as sp_fft

from .errors import ParameterError
from .motion import Motion
from .harmonics import (
    HarmonicDecomposition,
    channel_index as _channel_index,
    decompose_harmonics,
    fundamental_period_frames,
    partial_sum as _partial_sum,
    read_input as _read_input,
)
from .pose_signals import PoseSignals, from_pose_signals, to_pose_signals
from .rotations import closest_euler_branch

__all__ = ["equalize", "edit_harmonics", "texture_gain", "decompose_pose_signals", "pose_signal_units"]

_DOMAINS = ("lct", "dct", "harmonic")


# --------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------
def _check_bands(bands: object, fps: float) -> list[tuple[float, float, float]]:
    if bands is None or isinstance(bands, (str, bytes)):
        raise ParameterError(f"bands must be a list of (lo_hz, hi_hz, gain), got {bands!r}", parameter="bands")
    out = []
    try:
        items = list(bands)  # type: ignore[arg-type]
    except TypeError:
        raise ParameterError(f"bands must be a list of (lo_hz, hi_hz, gain), got {bands!r}", parameter="bands") from None
    for band in items:
        try:
            lo, hi, gain = (float(v) for v in band)
        except (TypeError, ValueError):
            raise ParameterError(f"a band is (lo_hz, hi_hz, gain), got {band!r}", parameter="bands") from None
        if not (math.isfinite(lo) and lo >= 0):
            raise ParameterError(f"a band's lo_hz must be finite and ≥ 0, got {band!r}", parameter="bands")
        if not (hi > lo) or math.isnan(hi):
            raise ParameterError(f"a band's hi_hz must exceed its lo_hz, got {band!r}", parameter="bands")
        if not math.isfinite(gain):
            raise ParameterError(f"a band's gain must be finite, got {band!r}", parameter="bands")
        out.append((lo, hi, gain))
    return out


def _gain_at(freq_hz: np.ndarray, bands: Sequence[tuple[float, float, float]]) -> np.ndarray:
    """Gain at each frequency: the product of the gains of the bands holding it
    (``lo ≤ f < hi``), 1 outside every band."""
    g = np.ones(np.shape(freq_hz))
    for lo, hi, gain in bands:
        inside = (freq_hz >= lo) & (freq_hz < hi)
        g = np.where(inside, g * gain, g)
    return g


class _Prepared:
    """The signals to filter, the rows filtered, and the way back to the motion.

    A motion's rows become its pose signals (:func:`motioncore.pose_signals.to_pose_signals`,
    as :func:`motioncore.retime` processes them): a joint's rotation is the log
    map about its mean rotation, the root's travel and turning are rates, so a
    filtered joint is a filtered rotation and a filtered path is integrated
    back from filtered rates. An array without channel names is filtered as
    it is.

    ``channels`` names what to filter, widened to whole signals (a rotation
    channel stands for its joint's rotation; the root's X and Z positions for
    its travel, X and Z rotations for its tilt); every channel of a joint the
    widened selection does not reach comes back exactly as it was.
    """

    def __init__(self, data_or_motion: object, fps: float | None, channels: Sequence[str | int] | None) -> None:
        data, self.fps, self.names = _read_input(data_or_motion, fps)
        self.data = data
        requested = list(range(data.shape[0])) if channels is None else [
            _channel_index(c, self.names) for c in channels
        ]
        if len(set(requested)) != len(requested):
            raise ParameterError(f"channels lists a channel twice: {channels!r}", parameter="channels")
        self.pose: PoseSignals | None = None
        if _is_motion(data_or_motion):
            self.signals, self.pose = to_pose_signals(data, self.names, fps=self.fps)
        else:
            self.signals = data
        units = _signal_units(self.pose, data.shape[0])
        unit_of = {r: u for u in units for r in u}
        self.rows = sorted({r for i in requested for r in unit_of[i]})
        self.x = self.signals[self.rows]

    @property
    def filtered_channels(self) -> tuple[str, ...]:
        return tuple(self.names[i] for i in self.rows)

    def result(self, filtered: np.ndarray) -> np.ndarray:
        if self.pose is None:
            out = self.data.copy()
            out[self.rows] = filtered
            return out
        y = self.signals.copy()
        y[self.rows] = filtered
        out = from_pose_signals(y, self.pose, out=y)
        _onto_input_branches(out, self.data, self.signals, self.pose)
        # Joints the filter did not reach come back exactly (the round trip
        # through the signals is exact only to rounding).
        reached = _reached_rows(self.rows, self.pose, self.data.shape[0])
        out[~reached] = self.data[~reached]
        return out


def _is_motion(obj: object) -> bool:
    # As read_input (motioncore._checks.motion_input) reads it: a Motion brings
    # channel names, so it is filtered as pose signals; anything else is an array.
    return isinstance(obj, Motion)


def _signal_units(pose: PoseSignals | None, n_rows: int) -> list[tuple[int, ...]]:
    """The rows filtered together: a log-map joint's three, the root's travel
    (X, Z positions: heading-frame velocity) and tilt (X, Z rotations); each
    other row alone."""
    units: list[tuple[int, ...]] = []
    if pose is not None:
        units.extend(tuple(int(r) for r in rows) for b in pose.batches for rows in b.rows)
        root = pose.root
        if root is not None:
            px, py, pz = root.pos_rows
            units.append(tuple(r for r in (px, pz) if r >= 0))
            if py >= 0:
                units.append((py,))
            if root.rot is not None:
                units.append((root.rot_row("X"), root.rot_row("Z")))
                units.append((root.rot_row("Y"),))
    units = [u for u in units if u]
    taken = {r for u in units for r in u}
    units.extend((r,) for r in range(n_rows) if r not in taken)
    return units


def _joint_rows(pose: PoseSignals) -> list[tuple[int, ...]]:
    """Every joint's rows (its channels, rotations and positions), by channel name."""
    joints: dict[str, list[int]] = {}
    for i, name in enumerate(pose.channels):
        joints.setdefault(name.rpartition(".")[0], []).append(i)
    return [tuple(rows) for rows in joints.values()]


def _reached_rows(rows: Sequence[int], pose: PoseSignals, n_rows: int) -> np.ndarray:
    """(n_channels,) bool: the channels of every joint that holds a filtered signal
    (a joint's channels are one rotation, the root's one path)."""
    filtered = np.zeros(n_rows, dtype=bool)
    filtered[list(rows)] = True
    reached = np.zeros(n_rows, dtype=bool)
    for joint in _joint_rows(pose):
        if filtered[list(joint)].any():
            reached[list(joint)] = True
    return reached


def _onto_input_branches(out: np.ndarray, data: np.ndarray, signals: np.ndarray, pose: PoseSignals) -> None:
    """In place: each Euler triple of ``out`` on the branch (and turns of 360°)
    nearest the input's own triple at the same frame, and each Euler row kept
    as a scalar with the input's own turns put back, so a filter adds no 360°
    jump and unit gains give the input's values, wraps included."""
    triples = [b.rows for b in pose.batches]
    if pose.root is not None and pose.root.rot is not None:
        triples.append(np.array([pose.root.rot.rows], dtype=np.intp))
    for rows in (r for group in triples for r in group):
        rows = list(rows)
        out[rows] = closest_euler_branch(out[rows].T, None, data[rows].T).T
    euler = pose.euler_rows
    if euler.size:
        out[euler] += data[euler] - signals[euler]


def _dct_filter(x: np.ndarray, fps: float, bands: Sequence[tuple[float, float, float]]) -> np.ndarray:
    n = x.shape[-1]
    coef = sp_fft.dct(x, type=2, norm="ortho", axis=-1)
    freq = np.arange(n) * fps / (2.0 * n)  # DCT-II basis k: k/2 cycles per clip
    return sp_fft.idct(coef * _gain_at(freq, bands), type=2, norm="ortho", axis=-1)


def _lct_filter(
    x: np.ndarray, fps: float, bands: Sequence[tuple[float, float, float]], block_length: int
) -> np.ndarray:
    from .lct import LappedCosineTransform

    lct = LappedCosineTransform(block_length)
    coef = lct.forward(x)  # (C, n_blocks, N)
    gains = _gain_at(lct.frequencies_hz(fps), bands)
    return lct.inverse(coef * gains, n_frames=x.shape[-1])


def _default_block_length(x: np.ndarray, fps: float) -> int:
    """One fundamental cycle (paper §5.1.2), from the cycle detector."""
    n = x.shape[-1]
    return int(max(4, min(round(fundamental_period_frames(x, fps)), n)))


# --------------------------------------------------------------------------
# filters
# --------------------------------------------------------------------------
def equalize(
    data: object,
    *,
    fps: float | None = None,
    bands: Iterable[tuple[float, float, float]],
    domain: str = "lct",
    block_length: int | None = None,
    channels: Sequence[str | int] | None = None,
    n_partials: int = 6,
    method: str = "stft",
) -> np.ndarray:
    """Band gains: a multiresolution equaliser for motion.

    Parameters
    ----------
    data : Motion or array_like [shape=(n_channels, n_frames)]
    fps : frames per second (required for an array; a Motion's own, and a
        contradicting fps is a ``ParameterError``)
    bands : [(lo_hz, hi_hz, gain), ...]; a frequency f is in a band when
        lo ≤ f < hi; overlapping bands multiply; outside every band the gain is 1
    domain :
        ``"lct"`` — the Lapped Cosine Transform (paper §4.1) with blocks of
        ``block_length`` frames (default one fundamental cycle); each
        coefficient is scaled by the gain at its bin centre (k + ½)·fps/(2N);
        ``"dct"`` — one orthonormal DCT-II over the clip, bins k·fps/(2n);
        ``"harmonic"`` — each partial a_k(t) cos φ_k(t) is scaled, frame by
        frame, by the gain at its instantaneous frequency; the trend by the
        gain at 0 Hz; the residual texture through the DCT
    block_length : LCT block, frames (≥ 2)
    channels : names or indices to filter (default: all; the others pass)
    n_partials, method : passed to :func:`decompose_harmonics` (harmonic domain)

    Returns
    -------
    np.ndarray [shape=(n_channels, n_frames)]
    """
    prep = _Prepared(data, fps, channels)
    bands = _check_bands(bands, prep.fps)
    if domain not in _DOMAINS:
        raise ParameterError(f"domain must be one of {_DOMAINS}, got {domain!r}", parameter="domain")
    x = prep.x
    if domain == "dct":
        return prep.result(_dct_filter(x, prep.fps, bands))
    if domain == "lct":
        if block_length is None:
            block_length = _default_block_length(x, prep.fps)
        if isinstance(block_length, bool) or not isinstance(block_length, (int, np.integer)) or block_length < 2:
            raise ParameterError(f"block_length must be an int ≥ 2, got {block_length!r}", parameter="block_length")
        return prep.result(_lct_filter(x, prep.fps, bands, int(block_length)))
    d = decompose_harmonics(x, fps=prep.fps, n_partials=n_partials, method=method, unwrap=False)
    gains = _gain_at(d.frequencies_hz, bands)  # (C, K, N)
    partial = _partial_sum(d.amplitudes * gains, d.phases)
    trend = d.trend * _gain_at(np.zeros(1), bands)[0]
    return prep.result(partial + trend + _dct_filter(d.residual, prep.fps, bands))


def _check_partial_map(values: Mapping[int, float] | None, name: str, n_partials: int) -> dict[int, float]:
    if values is None:
        return {}
    if not isinstance(values, Mapping):
        raise ParameterError(f"{name} must be a mapping partial → value, got {values!r}", parameter=name)
    out = {}
    for k, v in values.items():
        try:
            kk = int(k)
        except (TypeError, ValueError):
            raise ParameterError(f"{name}: partial numbers are integers, got {k!r}", parameter=name) from None
        if kk != k or not 1 <= kk <= n_partials:
            raise ParameterError(f"{name}: partial numbers run from 1 to {n_partials}, got {k!r}", parameter=name)
        try:
            fv = float(v)
        except (TypeError, ValueError):
            raise ParameterError(f"{name}[{k}] must be a number, got {v!r}", parameter=name) from None
        if not math.isfinite(fv):
            raise ParameterError(f"{name}[{k}] must be finite, got {v!r}", parameter=name)
        out[kk] = fv
    return out


def edit_harmonics(
    data: object,
    *,
    fps: float | None = None,
    gains: Mapping[int, float] | None = None,
    phase_shifts: Mapping[int, float] | None = None,
    n_partials: int = 6,
    channels: Sequence[str | int] | None = None,
    method: str = "stft",
    groups: object = None,
) -> np.ndarray:
    """Per-harmonic gain and phase edits (Unuma's emotion filters).

    The motion is decomposed (eq. (2)); partial k becomes
    ``gains[k]·a_k(t)·cos(φ_k(t) + phase_shifts[k])`` (partials not named keep
    gain 1 and shift 0); trend and residual are untouched. Partial 1 is the
    motion's fundamental cycle (one shared fundamental by default, see
    :func:`decompose_harmonics`'s ``groups``), so e.g. ``gains={2: 0}``
    removes the half-stride component of every channel.

    Parameters
    ----------
    data : Motion or array_like [shape=(n_channels, n_frames)]
    gains : {k: gain}, k in 1..n_partials
    phase_shifts : {k: radians}
    n_partials, method, groups : passed to :func:`decompose_harmonics`
    channels : names or indices to filter (default: all; the others pass)

    Returns
    -------
    np.ndarray [shape=(n_channels, n_frames)]
    """
    if isinstance(n_partials, bool) or not isinstance(n_partials, (int, np.integer)) or not 1 <= n_partials <= 64:
        raise ParameterError(f"n_partials must be an int in 1..64, got {n_partials!r}", parameter="n_partials")
    g_map = _check_partial_map(gains, "gains", int(n_partials))
    s_map = _check_partial_map(phase_shifts, "phase_shifts", int(n_partials))
    prep = _Prepared(data, fps, channels)
    d = decompose_harmonics(
        prep.x, fps=prep.fps, n_partials=n_partials, method=method, groups=_rows_groups(groups, prep), unwrap=False
    )
    k_gain = np.ones(d.n_partials)
    k_shift = np.zeros(d.n_partials)
    for k, v in g_map.items():
        k_gain[k - 1] = v
    for k, v in s_map.items():
        k_shift[k - 1] = v
    partial = _partial_sum(d.amplitudes * k_gain[None, :, None], d.phases + k_shift[None, :, None])
    return prep.result(partial + d.trend + d.residual)


def texture_gain(
    data: object,
    *,
    fps: float | None = None,
    gain: float,
    n_partials: int = 6,
    channels: Sequence[str | int] | None = None,
    method: str = "stft",
) -> np.ndarray:
    """More or less motion texture: ``trend + partials + gain·residual``.

    ``gain`` < 1 calms a motion (0 leaves the clean periodic motion on its
    trend), > 1 livens it; 1 returns the input.

    Returns
    -------
    np.ndarray [shape=(n_channels, n_frames)]
    """
    try:
        g = float(gain)
    except (TypeError, ValueError):
        raise ParameterError(f"gain must be a number, got {gain!r}", parameter="gain") from None
    if not math.isfinite(g):
        raise ParameterError(f"gain must be finite, got {gain!r}", parameter="gain")
    prep = _Prepared(data, fps, channels)
    d = decompose_harmonics(prep.x, fps=prep.fps, n_partials=n_partials, method=method, unwrap=False)
    return prep.result(_partial_sum(d.amplitudes, d.phases) + d.trend + g * d.residual)


def _rows_groups(groups: object, prep: _Prepared) -> object:
    """Groups given by input channel names/indices, re-expressed for the rows."""
    if groups is None or isinstance(groups, str):
        return groups
    pos = {src: i for i, src in enumerate(prep.rows)}

    def convert(members: object) -> list[int]:
        if isinstance(members, (str, int)):
            members = [members]
        out = []
        for m in members:  # type: ignore[union-attr]
            src = _channel_index(m, prep.names)
            if src not in pos:
                raise ParameterError(f"group channel {prep.names[src]!r} is not filtered", parameter="groups")
            out.append(pos[src])
        return out

    if isinstance(groups, Mapping):
        return {k: convert(v) for k, v in groups.items()}
    return [convert(v) for v in groups]  # type: ignore[union-attr]


# --------------------------------------------------------------------------
# the harmonic view of the signals the filters and retime process
# --------------------------------------------------------------------------
def _pose_signal_rows(pose: PoseSignals | None, n_channels: int
                     ) -> tuple[np.ndarray, tuple[str, ...] | None, tuple[str, ...]]:
    """How :func:`decompose_pose_signals` lays out a motion's pose signals:
    ``order`` [shape=(n_channels,)] (row i of the view is row ``order[i]`` of
    :func:`motioncore.pose_signals.to_pose_signals`' array), each view row's
    name (None: the motion's own names) and what it holds, with its unit.

    to_pose_signals writes a log-map joint's (x, y, z) into its rotation rows
    in the file's channel order (a ZYX joint's Zrotation row holds x); the view
    puts each component in the row of the channel about the same axis, so the
    row of ``RightLeg.Xrotation`` holds ``RightLeg.logmap_x``.
    """
    order = np.arange(n_channels)
    if pose is None:
        return order, None, ("as given",) * n_channels
    names = list(pose.channels)
    units = ["file units" if name.endswith("position") else "as given" for name in pose.channels]
    for r in pose.euler_rows:
        units[int(r)] = "deg, Euler (unwrapped)"
    for b in pose.batches:
        for jr, rows in zip(b.joints, b.rows):
            for component, axis in enumerate("xyz"):
                view_row = int(rows[b.order.index(axis.upper())])
                order[view_row] = int(rows[component])
                names[view_row] = f"{jr.joint}.logmap_{axis}"
                units[view_row] = f"deg, log map about the mean, {axis} component"
    root = pose.root
    if root is not None:
        px, py, pz = root.pos_rows
        frame = "heading frame" if root.rot is not None else "world"
        named = [(px, "sideways_velocity", f"units/s sideways ({frame})"),
                 (py, "height", "file units, height"),
                 (pz, "forward_velocity", f"units/s forward ({frame})")]
        if root.rot is not None:
            named += [(root.rot_row("X"), "tilt_x", "deg, tilt rotation vector x (heading frame)"),
                      (root.rot_row("Y"), "turning_rate", "deg/s, turning rate (about +Y)"),
                      (root.rot_row("Z"), "tilt_z", "deg, tilt rotation vector z (heading frame)")]
        for row, name, unit in named:
            if row >= 0:
                names[row], units[row] = f"{root.joint}.{name}", unit
    return order, tuple(names), tuple(units)


def pose_signal_units(pose: PoseSignals | None, n_channels: int) -> tuple[str, ...]:
    """What each row of :func:`decompose_pose_signals`' view of a motion's pose
    signals holds, with its unit (:func:`motioncore.pose_signals.to_pose_signals`);
    rows of an array without channel names hold the data as it is (``"as given"``)."""
    return _pose_signal_rows(pose, n_channels)[2]


def _signal_channel(c: object, motion_names: tuple[str, ...]) -> object:
    """A motion channel's name → its row (the view row named for what that
    channel's axis holds); signal names and indices pass through."""
    if isinstance(c, str) and c in motion_names:
        return motion_names.index(c)
    return c


def decompose_pose_signals(
    data: object, *, fps: float | None = None, channels: Sequence[str | int] | None = None, **options: object
) -> tuple[HarmonicDecomposition, tuple[str, ...]]:
    """:func:`motioncore.harmonics.decompose_harmonics` of a motion's pose
    signals, the signals the filters and :func:`motioncore.retime` process,
    and what each decomposed row holds (one unit string per row).

    Each row is named for what it holds: ``Joint.logmap_x|y|z`` (degrees of
    the joint's rotation vector about its mean, in the row of its X/Y/Z
    rotation channel), the root's ``forward_velocity``, ``sideways_velocity``,
    ``height``, ``tilt_x``, ``tilt_z`` and ``turning_rate``, and the motion's
    own channel name for a row that is still that channel (positions, joints
    kept as unwrapped Euler angles). ``channels`` and ``groups`` take these
    names, the motion's own channel names (the row about that channel's axis)
    or indices.

    ``options`` go to ``decompose_harmonics`` (``method``, ``n_partials``,
    ``fundamental_hz``, ``groups``, ``refine``); the signals are continuous
    already, so nothing is unwrapped.
    """
    raw, fps_v, names = _read_input(data, fps)
    pose = None
    x = raw
    if _is_motion(data):
        x, pose = to_pose_signals(raw, names, fps=fps_v)
    order, signal_names, units = _pose_signal_rows(pose, raw.shape[0])
    if channels is not None:
        channels = [_signal_channel(c, names) for c in channels]  # type: ignore[misc]
    groups = options.get("groups")
    if isinstance(groups, Mapping):
        options["groups"] = {k: [_signal_channel(c, names) for c in ([v] if isinstance(v, (str, int)) else v)]
                             for k, v in groups.items()}
    elif isinstance(groups, (list, tuple)):
        options["groups"] = [[_signal_channel(c, names) for c in ([v] if isinstance(v, (str, int)) else v)]
                             for v in groups]
    d = decompose_harmonics(Motion(data=x[order], channels=signal_names or names, frame_time=1.0 / fps_v),
                            channels=channels, unwrap=False, **options)  # type: ignore[arg-type]
    return d, tuple(units[i] for i in d.source_channels)

