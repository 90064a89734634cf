"""The harmonic decomposition's result (paper eq. (2)) and its synthesis.

``HarmonicDecomposition`` holds f(t) = trend(t) + Σ_k a_k(t) cos φ_k(t) +
residual(t) for C channels, K partials, N frames; ``synthesize`` rebuilds
it. Also here: the input handling shared by :mod:`motioncore.harmonics`,
:mod:`motioncore.harmonic_retime` and :mod:`motioncore.filters`
(``read_input``, ``channel_index``, ``unwrap_rotation_channels``, groups),
and the grid-to-frame helpers the fit and the retime share.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
from scipy.interpolate import CubicSpline

from ._checks import motion_input
from .errors import ParameterError
from .rotations import rotation_rows

__all__ = [
    "HarmonicDecomposition",
    "PhaseRelation",
    "synthesize",
    "partial_sum",
    "channel_index",
    "read_input",
    "unwrap_rotation_channels",
]

# Partials closer than this to Nyquist alias; they are left to the residual.
_NYQUIST_GUARD = 0.9


# --------------------------------------------------------------------------
# --------------------------------------------------------------------------
# results
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class PhaseRelation:
    """How group ``other`` moves against group ``reference`` (paper §6).

    ``frequency_ratio`` is the median f0(other)/f0(reference); ``multiple`` is
    that ratio rounded to an integer (≥ 1). ``lag_cycles`` in (−0.5, 0.5] is
    the circular mean of ψ_other − multiple·ψ_reference over time, in cycles of
    ``other`` (ψ = the group's fundamental phase, Φ plus the phase of the
    summed fundamental phasor of its channels). ``coherence`` in [0, 1] is the
    length of that circular mean: 1 when the lag never changes. ``strength``
    is ``"strong"`` (coherence ≥ 0.8 — a common periodic behaviour with phases
    locked to multiples of one fundamental) or ``"weak"``.
    """

    reference: str
    other: str
    lag_cycles: float
    coherence: float
    frequency_ratio: float
    multiple: int
    strength: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "reference": self.reference,
            "other": self.other,
            "lag_cycles": float(self.lag_cycles),
            "coherence": float(self.coherence),
            "frequency_ratio": float(self.frequency_ratio),
            "multiple": int(self.multiple),
            "strength": self.strength,
        }


@dataclass(frozen=True, eq=False)
class HarmonicDecomposition:
    """The harmonic decomposition of some channels (eq. (2)).

    Shapes (C = n_channels, K = n_partials, N = n_frames):

    amplitudes : (C, K, N) — a_k(t), in the channel's unit, ≥ 0
    frequencies_hz : (C, K, N) — instantaneous frequency φ_k'(t)/2π in Hz
        (a property, computed on first access)
    phases : (C, K, N) — φ_k(t) in radians, unwrapped along time
    trend : (C, N) — the mean/trend term
    residual : (C, N) — the noise ("motion texture"): data − trend − Σ partials
    explained_variance : (C,) — 1 − ‖residual‖²/‖data − trend‖², the share of
        the detrended variance the K partials explain (1.0 for a channel with
        nothing to explain)
    fundamental_hz : (G, N) — f0(t) of each group
    fundamental_phase : (G, N) — Φ(t) of each group, radians, Φ(0) = 0
    phase_offsets : (C, K) — amplitude-weighted circular mean of
        θ_k = φ_k − k·Φ_group, radians in (−π, π]
    channel_group : (C,) int — index of each channel's group
    groups : tuple of (name, channel indices into ``channels``)
    phase_relations : the relations between named groups (group mode only)
    channels : names of the C channels; ``source_channels`` their indices in
        the input
    fps : frames per second; ``method``: "stft" or "gabor", the picture the
        ridge was read from ("gabor" whenever a period track moved its band);
    period_source : "cycles" (motioncore.cycles), "local" (autocorrelation
        here) or "given" (fundamental_hz)
    """

    amplitudes: np.ndarray
    phases: np.ndarray
    trend: np.ndarray
    residual: np.ndarray
    explained_variance: np.ndarray
    fundamental_hz: np.ndarray
    fundamental_phase: np.ndarray
    phase_offsets: np.ndarray
    channel_group: np.ndarray
    groups: tuple[tuple[str, tuple[int, ...]], ...]
    phase_relations: tuple[PhaseRelation, ...]
    channels: tuple[str, ...]
    source_channels: tuple[int, ...]
    fps: float
    method: str
    period_source: str
    # The grid (frames) and the envelope phases θ_k on it, from which the
    # instantaneous frequencies are computed on first use.
    _grid: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    _theta_grid: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 0, 0)))
    _amp_grid: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 0, 0)))
    # (G, 2): first and last frame of each group's well-centred fit windows.
    _span_frames: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 2)))

    @cached_property
    def frequencies_hz(self) -> np.ndarray:
        """(C, K, N): instantaneous frequency φ_k'(t)/2π = k·f0(t) + θ_k'(t)/2π, Hz.

        Computed on first access (it is as large as ``amplitudes``) from the
        envelope phases θ_k on the fit's grid (a cubic spline's derivative).
        """
        n = self.n_frames
        frames = np.arange(n, dtype=np.float64)
        ks = np.arange(1, self.n_partials + 1)[None, :, None]
        if self._grid.size >= 4:
            dtheta = CubicSpline(self._grid, self._theta_grid, axis=-1)(frames, 1)
        elif self._grid.size >= 2:
            dtheta = np.gradient(_interp_frames(self._grid, self._theta_grid, frames), axis=-1)
        else:
            dtheta = np.zeros(self.amplitudes.shape)
        out = dtheta * (self.fps / (2 * math.pi))
        out += ks * self.fundamental_hz[self.channel_group][:, None, :]
        out.setflags(write=False)
        return out

    @property
    def n_channels(self) -> int:
        return self.amplitudes.shape[0]

    @property
    def n_partials(self) -> int:
        return self.amplitudes.shape[1]

    @property
    def n_frames(self) -> int:
        return self.amplitudes.shape[2]

    @property
    def partials(self) -> np.ndarray:
        """(C, K, N): each partial a_k(t)·cos φ_k(t)."""
        return self.amplitudes * np.cos(self.phases)

    def to_dict(
        self,
        *,
        max_frames: int | None = None,
        max_partials: int | None = None,
        channels: Sequence[str | int] | None = None,
        include_series: bool = True,
    ) -> dict[str, Any]:
        """A plain JSON-able form (lists of floats) for the service.

        ``max_frames`` decimates every time series by an integer stride so at
        most that many frames are returned (``times_s`` says which);
        ``max_partials`` keeps the first partials; ``channels`` keeps some
        channels (names or indices); ``include_series=False`` returns the
        summary only (no per-frame arrays).
        """
        if max_frames is not None and (not isinstance(max_frames, int) or max_frames < 1):
            raise ParameterError(f"max_frames must be an int ≥ 1, got {max_frames!r}", parameter="max_frames")
        if max_partials is not None and (not isinstance(max_partials, int) or max_partials < 1):
            raise ParameterError(
                f"max_partials must be an int ≥ 1, got {max_partials!r}", parameter="max_partials"
            )
        rows = list(range(self.n_channels))
        if channels is not None:
            rows = [channel_index(c, self.channels) for c in channels]
        n_k = self.n_partials if max_partials is None else min(max_partials, self.n_partials)
        stride = 1 if max_frames is None else max(1, math.ceil(self.n_frames / max_frames))
        frames = np.arange(0, self.n_frames, stride)

        def series(a: np.ndarray) -> list:
            return np.round(a, 9).tolist()

        out: dict[str, Any] = {
            "fps": float(self.fps),
            "method": self.method,
            "period_source": self.period_source,
            "n_frames": int(self.n_frames),
            "n_partials": int(n_k),
            "channels": [self.channels[r] for r in rows],
            "explained_variance": [float(self.explained_variance[r]) for r in rows],
            "phase_offsets": series(self.phase_offsets[rows, :n_k]),
            "groups": [
                {"name": name, "channels": [self.channels[i] for i in idx]} for name, idx in self.groups
            ],
            "channel_group": [int(self.channel_group[r]) for r in rows],
            "mean_fundamental_hz": [float(np.mean(f)) for f in self.fundamental_hz],
            "phase_relations": [r.to_dict() for r in self.phase_relations],
        }
        if include_series:
            out.update(
                {
                    "frame_stride": int(stride),
                    "times_s": series(frames / self.fps),
                    "fundamental_hz": series(self.fundamental_hz[:, frames]),
                    "amplitudes": series(self.amplitudes[rows][:, :n_k][:, :, frames]),
                    "frequencies_hz": series(self.frequencies_hz[rows][:, :n_k][:, :, frames]),
                    "phases": series(self.phases[rows][:, :n_k][:, :, frames]),
                    "trend": series(self.trend[rows][:, frames]),
                    "residual": series(self.residual[rows][:, frames]),
                }
            )
        return out


def synthesize(
    decomposition: HarmonicDecomposition,
    *,
    partials: bool | Iterable[int] = True,
    trend: bool = True,
    residual: bool = True,
) -> np.ndarray:
    """Rebuild a signal (C, N) from a decomposition (eq. (2)).

    ``partials`` is True (all), False (none) or an iterable of 1-based partial
    numbers. All three parts together give back the decomposed (unwrapped)
    input to rounding error; the partials alone give the clean periodic motion.
    """
    d = decomposition
    out = np.zeros(d.residual.shape, dtype=np.float64)
    if partials is True:
        out += partial_sum(d.amplitudes, d.phases)
    elif partials is not False:
        ks = sorted({int(k) for k in partials})
        for k in ks:
            if not 1 <= k <= d.n_partials:
                raise ParameterError(
                    f"partial numbers run from 1 to {d.n_partials}, got {k}", parameter="partials"
                )
        if ks:
            idx = [k - 1 for k in ks]
            out += partial_sum(d.amplitudes[:, idx], d.phases[:, idx])
    if trend:
        out += d.trend
    if residual:
        out += d.residual
    return out


def partial_sum(amplitudes: np.ndarray, phases: np.ndarray) -> np.ndarray:
    # One fixed summation order, shared by analysis and synthesis, so that
    # partials + trend + residual reproduces the input to the last bits.
    return np.einsum("ckn,ckn->cn", amplitudes, np.cos(phases))


# --------------------------------------------------------------------------
# input handling
# --------------------------------------------------------------------------

def channel_index(c: str | int, names: Sequence[str]) -> int:
    """The row of channel ``c`` (a name in ``names`` or an index); ParameterError otherwise."""
    if isinstance(c, (int, np.integer)) and not isinstance(c, bool):
        i = int(c)
        if not 0 <= i < len(names):
            raise ParameterError(f"channel index {i} out of range 0..{len(names) - 1}", parameter="channels")
        return i
    if isinstance(c, str):
        try:
            return list(names).index(c)
        except ValueError:
            raise ParameterError(f"no channel named {c!r}", parameter="channels") from None
    raise ParameterError(f"a channel is a name or an index, got {c!r}", parameter="channels")


def read_input(data_or_motion: object, fps: float | None) -> tuple[np.ndarray, float, tuple[str, ...]]:
    """(data (C, N) float64, fps, channel names) of a Motion or an array, by
    :func:`motioncore._checks.motion_input` (its errors and fps tolerance); an
    array's rows are named ``"channel_0"``, ``"channel_1"``, …. Not copied:
    never write to the data."""
    data, fps_value, names = motion_input(data_or_motion, fps)
    if names is None:
        names = tuple(f"channel_{i}" for i in range(data.shape[0]))
    return data, fps_value, names


def unwrap_rotation_channels(data: np.ndarray, names: Sequence[str]) -> np.ndarray:
    """Rotation channels (degrees, names ending in "rotation") made continuous
    (np.unwrap, period 360°). data [shape=(n_channels, n_frames)] → a new array,
    or ``data`` itself when it has no rotation channel."""
    rot = rotation_rows(tuple(names))
    if not rot.size:
        return data
    out = data.copy()
    out[rot] = np.unwrap(data[rot], period=360.0, axis=-1)
    return out


def _resolve_groups(
    groups: object, selected: list[int], names: Sequence[str]
) -> list[tuple[str, list[int]]]:
    """Groups as (name, positions into ``selected``); ungrouped channels alone."""
    pos = {src: i for i, src in enumerate(selected)}
    if groups is None or (isinstance(groups, str) and groups == "all"):
        return [("all", list(range(len(selected))))]
    if isinstance(groups, str):
        if groups != "each":
            raise ParameterError(
                f"groups must be None, 'all', 'each', a mapping or a list of channel lists, got {groups!r}",
                parameter="groups",
            )
        return [(names[src], [i]) for i, src in enumerate(selected)]
    if isinstance(groups, Mapping):
        items = [(str(k), v) for k, v in groups.items()]
    else:
        items = [(f"group_{i}", v) for i, v in enumerate(groups)]  # type: ignore[arg-type]
    out: list[tuple[str, list[int]]] = []
    used: set[int] = set()
    for gname, members in items:
        if isinstance(members, (str, int)):
            members = [members]
        idx = []
        for m in members:
            src = channel_index(m, names)
            if src not in pos:
                raise ParameterError(
                    f"group {gname!r} names channel {names[src]!r}, which is not selected",
                    parameter="groups",
                )
            if pos[src] in used:
                raise ParameterError(
                    f"channel {names[src]!r} is in two groups", parameter="groups"
                )
            used.add(pos[src])
            idx.append(pos[src])
        if not idx:
            raise ParameterError(f"group {gname!r} is empty", parameter="groups")
        out.append((gname, idx))
    for i, src in enumerate(selected):
        if i not in used:
            out.append((names[src], [i]))
    return out



def _interp_frames(grid: np.ndarray, values: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """Cubic interpolation along the last axis from the grid to every frame."""
    if grid.size < 4:
        flat = values.reshape(-1, grid.size)
        out = np.stack([np.interp(frames, grid, row) for row in flat])
        return out.reshape(values.shape[:-1] + (frames.size,))
    return CubicSpline(grid, values, axis=-1)(frames)


def _extend(values: np.ndarray, at: np.ndarray) -> np.ndarray:
    """values (..., N) at integer frames ``at``, held constant past the end."""
    return values[..., np.minimum(at, values.shape[-1] - 1)]


def _cumtrapz(y: np.ndarray) -> np.ndarray:
    out = np.zeros_like(y)
    out[..., 1:] = np.cumsum(0.5 * (y[..., 1:] + y[..., :-1]), axis=-1)
    return out


def _phase_relations(
    group_list: list[tuple[str, list[int]]],
    groups: object,
    env: np.ndarray,
    phase: np.ndarray,
    f0: np.ndarray,
    x: np.ndarray,
    channel_group: np.ndarray,
) -> tuple[PhaseRelation, ...]:
    # Only the groups the caller named: singletons of the default mode would
    # give a quadratic number of pairs nobody asked for.
    if groups is None or isinstance(groups, str):
        return ()
    named = len(groups) if not isinstance(groups, str) else 0  # type: ignore[arg-type]
    if named < 2:
        return ()
    scale = x.std(axis=-1)
    scale = np.where(scale > 1e-12, scale, 1.0)
    psi = []
    weight = []
    for g in range(named):
        idx = group_list[g][1]
        phasor = (env[idx, 0, :] / scale[idx, None]).sum(axis=0)
        psi.append(phase[g] + np.angle(phasor))
        weight.append(np.abs(phasor))
    out = []
    for a in range(named):
        for b in range(a + 1, named):
            ratio = float(np.median(f0[b] / f0[a]))
            mult = max(1, int(round(ratio)))
            w = np.minimum(weight[a], weight[b])
            if not np.any(w > 0):
                w = np.ones_like(w)
            z = np.sum(w * np.exp(1j * (psi[b] - mult * psi[a]))) / np.sum(w)
            lag = float(np.angle(z) / (2 * math.pi))
            if lag <= -0.5:
                lag += 1.0
            coh = float(np.abs(z))
            out.append(
                PhaseRelation(
                    reference=group_list[a][0],
                    other=group_list[b][0],
                    lag_cycles=lag,
                    coherence=coh,
                    frequency_ratio=ratio,
                    multiple=mult,
                    strength="strong" if coh >= 0.8 else "weak",
                )
            )
    return tuple(out)
