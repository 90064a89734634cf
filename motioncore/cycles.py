"""Cycle detection: the public API (paper §5.1.2, "The window computation").

The fundamental cycle of a motion path is the distance between consecutive
maxima of its tapered autocorrelation (paper Fig. 7). :func:`detect_cycles`
returns, for a motion or an array (n_channels, n_frames), the whole-skeleton
fundamental (group ``"all"``), optional joint groups, per-channel estimates, a
whole-clip seam test (a clip that is itself one loop) and a period track.

The concepts live in their own modules: the estimator
(:mod:`motioncore.autocorrelation`), the channel weights
(:mod:`motioncore.cycle_weights`), the whole-clip seam
(:mod:`motioncore.cycle_seam`) and the period track
(:mod:`motioncore.period_track`). The design and its reasons:
``docs/notes/cycles.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from ._checks import motion_input, positive_number
from .autocorrelation import (  # noqa: F401  (re-exported for existing importers)
    CYCLIC_CONFIDENCE,
    _NO_CYCLE,
    _Estimate,
    _Spectra,
    _channel_ac,
    _channel_meta,
    _estimate,
    _json_float,
    _spectra,
    _unwrapped,
    _window_coarse_ac,
    _window_terms,
    windowed_autocorrelation,
)
from .cycle_seam import (  # noqa: F401
    SEAM_CONFIDENCE,
    SeamCycle,
    _circular_steps,
    _root_position_rows,
    _seam_applicable,
    _seam_cycle,
    _seam_weights,
    loop_cycle,
)
from .cycle_weights import _analyse_group, _median, _periodicity  # noqa: F401
from .errors import ParameterError
from .period_track import TrackPoint, _track

__all__ = [
    "CYCLIC_CONFIDENCE",
    "ChannelCycle",
    "GroupCycle",
    "TrackPoint",
    "CycleAnalysis",
    "SeamCycle",
    "SEAM_CONFIDENCE",
    "loop_cycle",
    "detect_cycles",
    "default_joint_groups",
    "windowed_autocorrelation",
]


@dataclass(frozen=True)
class ChannelCycle:
    """The fundamental of one channel: ``period_frames`` (sub-frame), seconds, confidence."""

    name: str
    period_frames: float
    period_s: float
    confidence: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "period_frames": _json_float(self.period_frames),
            "period_s": _json_float(self.period_s),
            "confidence": float(self.confidence),
        }


@dataclass(frozen=True)
class GroupCycle:
    """The common fundamental of a group of channels (``channels`` are channel names).

    ``period_source`` (added, default ``"autocorrelation"``): where the period
    came from, ``"autocorrelation"``, ``"seam"`` (the whole clip is one
    loopable cycle, :class:`SeamCycle`) or ``"none"`` (no candidate).
    """

    name: str
    channels: tuple[str, ...]
    period_frames: float
    period_s: float
    confidence: float
    period_source: str = "autocorrelation"

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "channels": list(self.channels),
            "period_frames": _json_float(self.period_frames),
            "period_s": _json_float(self.period_s),
            "confidence": float(self.confidence),
            "period_source": self.period_source,
        }


@dataclass(frozen=True, eq=False)
class CycleAnalysis:
    """What :func:`detect_cycles` found.

    Attributes
    ----------
    period_frames : float
        The whole-skeleton (group ``"all"``) fundamental, in frames, below one
        frame; NaN when no cycle candidate exists.
    period_s : float, the same in seconds
    confidence : float in [0, 1]
    is_cyclic : bool, ``confidence ≥ CYCLIC_CONFIDENCE``
    fps : float
    n_frames : int
    per_channel : tuple of ChannelCycle, one per channel, in channel order
    groups : dict name → GroupCycle; always holds ``"all"``
    track : tuple of TrackPoint (empty when not asked for or the clip is too short)
    lags_frames : np.ndarray [shape=(n_lags,)], lags 0, 1, … in frames
    autocorrelation : np.ndarray [shape=(n_lags,)]
        The group ``"all"`` windowed autocorrelation ``a`` (1 at lag 0), as the
        paper plots it in Fig. 7 (b).
    period_source : str (added)
        ``"autocorrelation"`` (the maxima of ``autocorrelation``), ``"seam"``
        (the clip is itself one loopable cycle: ``period_frames`` is the whole
        clip, ``n_frames − 1`` or ``n_frames``, and ``confidence`` is the
        seam's, see :class:`SeamCycle`), or ``"none"`` (no candidate: NaN).
    seam : SeamCycle or None (added)
        The whole-clip seam test of group ``"all"``; None when it was not
        applicable (fewer than 8 frames, a period range that excludes the whole
        clip, or an autocorrelation that already sees 2.5 cycles or more).
    """

    period_frames: float
    period_s: float
    confidence: float
    is_cyclic: bool
    fps: float
    n_frames: int
    per_channel: tuple[ChannelCycle, ...]
    groups: dict[str, GroupCycle]
    track: tuple[TrackPoint, ...]
    lags_frames: np.ndarray
    autocorrelation: np.ndarray
    period_source: str = "autocorrelation"
    seam: SeamCycle | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able python (floats, lists, dicts); NaN periods become None."""
        return {
            "period_frames": _json_float(self.period_frames),
            "period_s": _json_float(self.period_s),
            "confidence": float(self.confidence),
            "is_cyclic": bool(self.is_cyclic),
            "fps": float(self.fps),
            "n_frames": int(self.n_frames),
            "per_channel": [c.to_dict() for c in self.per_channel],
            "groups": {name: g.to_dict() for name, g in self.groups.items()},
            "track": [p.to_dict() for p in self.track],
            "lags_frames": [float(v) for v in self.lags_frames],
            "autocorrelation": [float(v) for v in self.autocorrelation],
            "period_source": self.period_source,
            "seam": None if self.seam is None else self.seam.to_dict(),
        }


# -- inputs ------------------------------------------------------------------


def _coerce_input(
    data_or_motion: object, fps: float | None, channels: Sequence[str] | None
) -> tuple[np.ndarray, float, tuple[str, ...]]:
    """(data, fps, names) by :func:`motioncore._checks.motion_input`; an array's
    rows are named ``"0"``, ``"1"``, … unless ``channels`` names them."""
    data, fps_value, names = motion_input(data_or_motion, fps, channels)
    if names is None:
        names = tuple(str(i) for i in range(data.shape[0]))
    return data, fps_value, names


def _resolve_group(name: str, members: Sequence[str], channels: tuple[str, ...]) -> list[int]:
    if isinstance(members, str):
        members = [members]
    index = {c: i for i, c in enumerate(channels)}
    out: list[int] = []
    for member in members:
        member = str(member)
        if member in index:
            hits = [index[member]]
        else:
            prefix = member + "."
            hits = [i for i, c in enumerate(channels) if c.startswith(prefix)]
        if not hits:
            raise ParameterError(
                f"group {name!r}: {member!r} is neither a channel nor a joint of this motion",
                parameter="groups",
            )
        out.extend(h for h in hits if h not in out)
    return out


def detect_cycles(
    data_or_motion: object,
    *,
    fps: float | None = None,
    channels: Sequence[str] | None = None,
    groups: Mapping[str, Sequence[str]] | None = None,
    track: bool = True,
    min_period_frames: float | None = None,
    max_period_frames: float | None = None,
    track_window_frames: int | None = None,
    per_channel: bool = True,
) -> CycleAnalysis:
    """Find the fundamental cycle of a motion (paper §5.1.2, Fig. 7).

    Parameters
    ----------
    data_or_motion : Motion, or array_like [shape=(n_channels, n_frames)] or [shape=(n_frames,)]
        For a Motion, ``fps`` and channel names come from it. Rotation channels
        (names ending in ``rotation``, degrees) are unwrapped; every channel is
        linearly detrended.
    fps : float > 0, frames per second (required for an array)
    channels : sequence of str, channel names for an array (default ``"0"``, ``"1"``, …)
    groups : mapping name → joint or channel names, optional
        Extra groups analysed as one (``{"legs": ["LeftUpLeg", "RightUpLeg"]}``;
        a joint name stands for all its channels). ``"all"`` (every channel) is
        always computed. :func:`default_joint_groups` proposes some.
    track : bool, compute the period track over a sliding window
    min_period_frames : float, shortest period looked for (default ``max(2, 0.1 s)``)
    max_period_frames : float, longest period looked for (default ``n_frames / 2``
        for the autocorrelation, and the whole clip for the seam test: see
        ``docs/notes/cycles.md``; an explicit value below ``n_frames − 1`` turns the
        seam test off)
    track_window_frames : int, the track's window (default 3.5 periods when cyclic, ≥ 3 s)
    per_channel : bool, also estimate each channel on its own (default True;
        False skips that work and leaves ``per_channel`` empty)

    Returns
    -------
    CycleAnalysis
        ``period_frames`` is the group ``"all"`` fundamental (NaN when there is
        no candidate at all); use it only when ``is_cyclic``. A clip that is
        itself one loopable cycle (its end meets its start: :class:`SeamCycle`)
        reports the whole clip, ``n_frames − 1`` or ``n_frames`` frames, with
        ``period_source="seam"`` and the seam test in ``seam``; otherwise the
        period is the autocorrelation's (``period_source="autocorrelation"``). For speed (a
        retime), pass ``track=False, per_channel=False``: what remains is one
        FFT pass over the channels and one inverse FFT per group.
    """
    data, fps, names = _coerce_input(data_or_motion, fps, channels)
    n_frames = data.shape[1]
    min_lag, max_lag = _lag_range(fps, n_frames, min_period_frames, max_period_frames)
    group_indices = {str(gname): _resolve_group(str(gname), members, names)
                     for gname, members in _checked_groups(groups).items()}
    _check_track_window(track_window_frames)
    lags_range = {"min_lag": min_lag, "max_lag": max_lag}
    # The whole-clip seam is looked at only when the period range lets a
    # cycle span the whole clip (the default does).
    seam_max = None if max_period_frames is None else max_lag

    # Unwrapped once (np.unwrap treats each row alone): the spectra and the
    # seam test both read it.
    unwrapped = _unwrapped(data, _channel_meta(names).rot_rows)
    sp = _spectra(unwrapped, names, np.zeros(data.shape[0], dtype=bool))
    est_ac, combined, group_results, seam_all = _group_cycles(
        unwrapped, sp, names, group_indices, fps, lags_range, seam_max)
    channel_results = _channel_cycles(sp, names, fps, lags_range) if per_channel else ()
    track_points: tuple[TrackPoint, ...] = ()
    if track:
        track_points = _track(
            # The autocorrelation's period sizes the windows (a seam period is
            # the whole clip).
            data, names, fps, est_ac.period_frames, est_ac.confidence >= CYCLIC_CONFIDENCE,
            track_window_frames, min_lag, seam_max,
        )
    return _analysis(fps, n_frames, group_results, channel_results, track_points, combined, seam_all)


def _group_cycles(
    unwrapped: np.ndarray, sp: _Spectra, names: tuple[str, ...],
    group_indices: Mapping[str, list[int]], fps: float, lags_range: Mapping[str, float],
    seam_max: float | None,
) -> tuple[_Estimate, np.ndarray, dict[str, GroupCycle], SeamCycle | None]:
    """Each group's common fundamental, ``"all"`` first, after its seam test.

    Returns group ``"all"``'s autocorrelation estimate (before the seam test)
    and its combined curve ``a`` (n_frames,), the groups, and ``"all"``'s seam.
    """
    periodicity = _periodicity(sp, **lags_range)
    min_lag = lags_range["min_lag"]
    est_ac, combined = _analyse_group(sp, names, periodicity, None, **lags_range)
    est_all, source_all, seam_all = _with_seam(
        unwrapped, sp, names, None, est_ac, min_lag=min_lag, seam_max=seam_max)
    results = {"all": _group_cycle("all", names, est_all, fps, source_all)}
    for gname, idx in group_indices.items():
        est, _ = _analyse_group(sp, names, periodicity, idx, **lags_range)
        est, source, _ = _with_seam(unwrapped, sp, names, idx, est, min_lag=min_lag,
                                    seam_max=seam_max)
        results[gname] = _group_cycle(gname, tuple(names[i] for i in idx), est, fps, source)
    return est_ac, combined, results, seam_all


def _analysis(
    fps: float, n_frames: int, groups: dict[str, GroupCycle],
    per_channel: tuple[ChannelCycle, ...], track: tuple[TrackPoint, ...],
    combined: np.ndarray, seam: SeamCycle | None,
) -> CycleAnalysis:
    """The :class:`CycleAnalysis`, its top-level figures those of group ``"all"``."""
    lags = np.arange(n_frames, dtype=np.float64)
    combined = np.array(combined, dtype=np.float64)
    lags.setflags(write=False)
    combined.setflags(write=False)
    whole = groups["all"]
    return CycleAnalysis(
        period_frames=whole.period_frames,
        period_s=whole.period_s,
        confidence=whole.confidence,
        is_cyclic=bool(whole.confidence >= CYCLIC_CONFIDENCE),
        fps=fps,
        n_frames=n_frames,
        per_channel=per_channel,
        groups=groups,
        track=track,
        lags_frames=lags,
        autocorrelation=combined,
        period_source=whole.period_source,
        seam=seam,
    )


def _lag_range(fps: float, n_frames: int, min_period_frames: float | None,
               max_period_frames: float | None) -> tuple[float, float]:
    """(min_lag, max_lag) in frames: the defaults ``max(2, 0.1 s)`` and ``n_frames / 2``."""
    min_lag = max(2.0, 0.1 * fps) if min_period_frames is None else positive_number(
        min_period_frames, "min_period_frames"
    )
    max_lag = n_frames / 2.0 if max_period_frames is None else positive_number(
        max_period_frames, "max_period_frames"
    )
    if max_lag < min_lag and min_period_frames is not None and max_period_frames is not None:
        # Only a contradiction the caller wrote; a clip too short for the
        # default range simply has no cycle.
        raise ParameterError(
            f"max_period_frames ({max_lag}) is below min_period_frames ({min_lag})",
            parameter="max_period_frames",
        )
    return min_lag, max_lag


def _checked_groups(groups: Mapping[str, Sequence[str]] | None) -> Mapping[str, Sequence[str]]:
    groups = groups or {}
    if any(str(gname) == "all" for gname in groups):
        raise ParameterError('the group name "all" is reserved', parameter="groups")
    return groups


def _check_track_window(track_window_frames: int | None) -> None:
    if track_window_frames is None:
        return
    if isinstance(track_window_frames, bool) or int(track_window_frames) != track_window_frames:
        raise ParameterError(
            f"track_window_frames must be an integer, got {track_window_frames!r}",
            parameter="track_window_frames",
        )
    if track_window_frames < 4:
        raise ParameterError(
            f"track_window_frames must be ≥ 4, got {track_window_frames}",
            parameter="track_window_frames",
        )


def _with_seam(
    unwrapped: np.ndarray, sp: _Spectra, names: tuple[str, ...], rows: Sequence[int] | None,
    est: _Estimate, *, min_lag: float, seam_max: float | None,
) -> tuple[_Estimate, str, SeamCycle | None]:
    """The group's estimate after the whole-clip seam test: (estimate, period_source, seam)."""
    n_frames = unwrapped.shape[1]
    source = "autocorrelation" if math.isfinite(est.period_frames) else "none"
    if not _seam_applicable(n_frames, est, min_lag=min_lag, max_lag=seam_max):
        return est, source, None
    if rows is None:  # the whole skeleton: no gathers
        weights = _seam_weights(sp.spread, names, sp.energy)
        seam = _seam_cycle(unwrapped, names, weights, est, min_lag=min_lag, max_lag=seam_max)
    else:
        idx = np.asarray(rows, dtype=np.intp)
        sub = tuple(names[i] for i in idx)
        weights = _seam_weights(sp.spread[idx], sub, sp.energy[idx])
        seam = _seam_cycle(unwrapped[idx], sub, weights, est, min_lag=min_lag, max_lag=seam_max)
    if seam is not None and seam.accepted:
        return _Estimate(float(seam.period_frames), seam.confidence), "seam", seam
    return est, source, seam


def _channel_cycles(sp: _Spectra, names: tuple[str, ...], fps: float,
                    lags_range: Mapping[str, float]) -> tuple[ChannelCycle, ...]:
    """Each channel's own fundamental, in channel order."""
    a = _channel_ac(sp)
    items = []
    for i, name in enumerate(names):
        est = _estimate(a[i], sp.window_ac, **lags_range) if sp.energy[i] > 0 else _NO_CYCLE
        items.append(ChannelCycle(name, est.period_frames, est.period_frames / fps, est.confidence))
    return tuple(items)


def _group_cycle(
    name: str, channels: tuple[str, ...], est: _Estimate, fps: float, source: str
) -> GroupCycle:
    return GroupCycle(name, channels, est.period_frames, est.period_frames / fps, est.confidence,
                      source)


# -- joint groups ---------------------------------------------------------------

_GROUP_WORDS: dict[str, tuple[str, ...]] = {
    # Order matters: a joint goes to the first group whose words it contains.
    "hands": ("thumb", "index", "middle", "ring", "pinky", "finger", "hand", "wrist"),
    "legs": ("upleg", "thigh", "leg", "knee", "shin", "calf", "foot", "ankle", "toe", "heel"),
    "arms": ("collar", "clavicle", "shoulder", "arm", "elbow"),
    "spine": ("spine", "chest", "torso", "abdomen", "back", "waist", "neck", "head"),
}


def default_joint_groups(skeleton_or_channels: object) -> dict[str, list[str]]:
    """Propose joint groups from joint names (a heuristic; never required).

    Parameters
    ----------
    skeleton_or_channels : Skeleton, Motion, or sequence of channel/joint names

    Returns
    -------
    dict group name → joint names, only the groups that found joints, among
    ``"legs"`` (upleg/thigh/leg/knee/shin/foot/ankle/toe…), ``"arms"``
    (collar/clavicle/shoulder/arm/elbow…), ``"hands"`` (hand/wrist/fingers),
    ``"spine"`` (spine/chest/neck/head…) and ``"root"`` (the root joint(s)).
    Names are matched case-insensitively after dropping a ``prefix:``
    (``mixamorig:LeftUpLeg``); a joint named ``*Hip`` that is not a root
    counts as a leg (``LeftHip`` is a thigh). A non-humanoid skeleton (a crab)
    may get no group but ``"root"``: pass your own groups then.
    """
    from .motion import Motion, Skeleton

    roots: set[str] = set()
    if isinstance(skeleton_or_channels, Motion):
        skeleton_or_channels = (
            skeleton_or_channels.skeleton
            if skeleton_or_channels.skeleton is not None
            else skeleton_or_channels.channels
        )
    if isinstance(skeleton_or_channels, Skeleton):
        joints = [j.name for j in skeleton_or_channels.joints]
        roots = {skeleton_or_channels.joints[i].name for i in skeleton_or_channels.roots}
    else:
        joints = []
        for name in skeleton_or_channels:  # type: ignore[union-attr]
            joint = str(name).split(".")[0] if "." in str(name) else str(name)
            if joint not in joints:
                joints.append(joint)
        if joints:
            roots = {joints[0]}
    groups: dict[str, list[str]] = {}
    for joint in joints:
        if joint in roots:
            groups.setdefault("root", []).append(joint)
            continue
        bare = joint.split(":")[-1].lower()
        chosen = None
        for gname, words in _GROUP_WORDS.items():
            if any(w in bare for w in words):
                chosen = gname
                break
        if chosen is None and "hip" in bare:
            chosen = "legs"
        if chosen is not None:
            groups.setdefault(chosen, []).append(joint)
    return groups
