"""The operations registry, shared by the endpoints and the job system.

``OPERATIONS[name]`` is an :class:`Operation`: a pydantic ``params_model`` and
``run(params, *, store, progress) -> dict`` returning the JSON-able result.
``POST /v1/<operation>`` and a job (``POST /v1/jobs`` or ``Prefer:
respond-async``) call the same ``run``, so a synchronous answer and a job's
result are identical. The functions here only translate: params → motioncore
call → plain dict. No signal processing lives in the service.

Motion input: every operation except ``lct_inverse`` takes exactly one of
``motion`` (the JSON form inline) or ``motion_id`` (a stored motion); the
endpoints may also hand over an already parsed ``Motion`` (an uploaded file),
which counts as the one source.

``progress(p)`` (0 ≤ p ≤ 1) is called between stages; it returns False once the
job was cancelled, and the operation then raises ``JobCancelled``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Literal, Mapping

import numpy as np
import orjson
from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, model_validator

from motioncore import Motion, motion_from_json, motion_to_json
from motioncore.errors import MotionValidationError, ParameterError
from motioncore.frame_rate import MAX_FPS, MIN_FPS
from motioncore.retime import check_loop_length, has_cycle

from .analysis_cache import decode_stored, plan_for_request
from .errors import LimitExceeded, NotFound
from .fields import attributes
from .jobs.runner import JobCancelled  # the runner owns it (it also raises it from progress itself)
from .limits import check_request_memory
from .schemas import EXAMPLE_MOTION, MotionJSON
from .store.base import Store

if TYPE_CHECKING:
    from .settings import Settings

__all__ = [
    "OPERATIONS",
    "Operation",
    "OperationResult",
    "Limits",
    "JobCancelled",
    "MotionParams",
    "CyclesParams",
    "LctParams",
    "LctInverseParams",
    "HarmonicsParams",
    "RetimeParams",
    "FilterParams",
    "Band",
    "get_operation",
    "validate_params",
    "check_request",
    "run_operation",
]

Progress = Callable[[float], bool]


# -- limits ------------------------------------------------------------------------


@dataclass(frozen=True)
class Limits:
    """The server's limits an operation checks (from ``Settings``)."""

    max_frames: int = 200_000
    max_channels: int = 2_048
    min_factor: float = 0.25
    max_factor: float = 8.0
    max_request_memory_mb: float = 1024

    @classmethod
    def from_settings(cls, settings: Settings) -> Limits:
        return cls(max_frames=settings.max_frames, max_channels=settings.max_channels,
                   min_factor=settings.min_factor, max_factor=settings.max_factor,
                   max_request_memory_mb=settings.max_request_memory_mb)

    def check_memory(self, operation: str, params: BaseModel, motion: Motion | None) -> None:
        """The request's estimated memory against the budget (``service.limits``)."""
        if motion is not None:
            n_channels, n_frames, fps = motion.n_channels, motion.n_frames, motion.fps
        else:  # lct_inverse: the image's rows and frames
            image = getattr(params, "coefficients", None) or [[]]
            n_channels, n_frames = len(image), len(image[0]) * int(getattr(params, "block_length", 1))
            fps = float(getattr(params, "fps", 30.0))
        check_request_memory(operation, params, n_channels=n_channels, n_frames=n_frames, fps=fps,
                             budget_mb=self.max_request_memory_mb)

    def check_motion(self, motion: Motion) -> None:
        if motion.n_frames > self.max_frames:
            raise LimitExceeded(
                f"the motion has {motion.n_frames} frames; this server accepts at most {self.max_frames} "
                "(CADENCE_MAX_FRAMES)", limit_name="max_frames", limit=self.max_frames)
        if motion.n_channels > self.max_channels:
            raise LimitExceeded(
                f"the motion has {motion.n_channels} channels; this server accepts at most {self.max_channels} "
                "(CADENCE_MAX_CHANNELS)", limit_name="max_channels", limit=self.max_channels)

    def check_output_frames(self, n_frames: int, *, what: str = "the result") -> None:
        if n_frames > self.max_frames:
            raise LimitExceeded(
                f"{what} would have {n_frames} frames; this server returns at most {self.max_frames} "
                "(CADENCE_MAX_FRAMES)", limit_name="max_frames", limit=self.max_frames)


DEFAULT_LIMITS = Limits()


# -- params ------------------------------------------------------------------------

# The validation context key an endpoint sets when it already holds the motion
# (an uploaded file): then neither "motion" nor "motion_id" may be given.
MOTION_ATTACHED = "motion_attached"


class _Params(BaseModel):
    model_config = ConfigDict(extra="forbid")


_FPS_DOC = ("Output frame rate, frames per second (default: the input's). The result is resampled to it "
            "over the same duration: rotations per joint on the rotation group, positions by a cubic spline; "
            "end segments (a bind pose frame 0, a pose held after a jump) apart, as the retime keeps them. "
            "A loop's frames at fps are equal steps around its period (its seam one step too), made in a "
            "length the rate ratio divides where one exists. "
            "The answer's `frame_rate` gives the output's rate and frames (`fps`, `n_frames`) and the input's "
            "as its Frame Time reads (`input_fps` = 1 / `input_frame_time`, the figure `report.fps` gives: "
            "120.00048 for .0083333), with `nominal_input_fps`, the whole rate that Frame Time was written for "
            "(120), at which the output instants count the input frames; the `report` "
            "counts frames at the input's rate, where the retime ran (`report.fps`): `n_frames_out`, "
            "`cycle.period_frames`, `loop_period_frames` and the frames of `report.cadence` "
            "(\"6 whole cycle(s) of 115.7 frames\" at 120 fps is 57.9 frames a cycle at `fps` 60: "
            "multiply by `frame_rate.fps / report.fps`); its seconds hold at any rate.")


class MotionParams(_Params):
    """Exactly one motion source: ``motion`` inline, or ``motion_id``."""

    motion: MotionJSON | None = Field(None, description="The motion, inline (JSON form).")
    motion_id: str | None = Field(None, min_length=1, max_length=200, description="A stored motion's id.")

    @model_validator(mode="after")
    def _one_source(self, info: ValidationInfo) -> "MotionParams":
        attached = bool(info.context and info.context.get(MOTION_ATTACHED))
        n_sources = (self.motion is not None) + (self.motion_id is not None) + attached
        if n_sources != 1:
            what = "none" if n_sources == 0 else "several"
            raise ValueError(f"give exactly one motion: 'motion' (inline), 'motion_id' or a file upload; got {what}")
        return self


class CyclesParams(MotionParams):
    """Fundamental cycle (paper §5.1.2): whole skeleton, per channel, per group, over time."""

    model_config = ConfigDict(json_schema_extra={"examples": [{"motion": EXAMPLE_MOTION, "track": False}]})

    groups: dict[str, list[str]] | None = Field(
        None, description='Extra groups analysed as one, e.g. {"legs": ["LeftUpLeg", "RightUpLeg"]}.')
    track: bool = Field(True, description="Compute the period track over a sliding window.")
    per_channel: bool = Field(True, description="Also estimate each channel on its own.")
    min_period_frames: float | None = Field(None, gt=0, le=1e6)
    max_period_frames: float | None = Field(None, gt=0, le=1e6)
    track_window_frames: int | None = Field(None, ge=2, le=10_000_000)


class LctParams(MotionParams):
    """The LCT time × frequency image (paper §4.1)."""

    model_config = ConfigDict(json_schema_extra={"examples": [{"motion": EXAMPLE_MOTION, "block_length": 16}]})

    block_length: int | None = Field(
        None, ge=2, le=1_000_000,
        description="Frames per block; default: the detected fundamental period, rounded.")
    window: Literal["sine", "kbd"] = "sine"
    kbd_alpha: float = Field(4.0, gt=0, le=1000)
    channels: list[str] | None = Field(None, min_length=1, description="Only these channels (default: all).")


class LctInverseParams(_Params):
    """An LCT image (as POST /v1/lct returns it, possibly edited) back to a motion."""

    model_config = ConfigDict(json_schema_extra={"examples": [{"coefficients": [[[1.0] + [0.0] * 15, [0.5] + [0.0] * 15]], "block_length": 16, "fps": 30.0}]})

    coefficients: list[list[list[float]]] = Field(
        min_length=1, description="[n_channels][n_blocks][block_length] coefficients.")
    block_length: int = Field(ge=2, le=1_000_000)
    fps: float = Field(gt=0, le=1e6)
    n_frames: int | None = Field(None, ge=1, le=100_000_000,
                                 description="Frames to return (default n_blocks × block_length).")
    window: Literal["sine", "kbd"] = "sine"
    kbd_alpha: float = Field(4.0, gt=0, le=1000)
    channels: list[str] | None = Field(None, description="One name per coefficient row (default '0', '1', …).")
    output_fps: float | None = Field(
        None, ge=MIN_FPS, le=MAX_FPS,
        description="Resample the motion to this frame rate, same duration (default: fps, the image's own).")


class HarmonicsParams(MotionParams):
    """Partials a_k(t) cos φ_k(t), trend and noise (paper §4.2, eq. (2))."""

    model_config = ConfigDict(json_schema_extra={"examples": [{"motion": EXAMPLE_MOTION, "n_partials": 3}]})

    method: Literal["stft", "gabor"] = "stft"
    n_partials: int = Field(6, ge=1, le=64)
    fundamental_hz: float | None = Field(None, gt=0, le=1000)
    channels: list[str] | None = Field(None, min_length=1)
    groups: Literal["all"] | dict[str, list[str]] | None = Field(
        None, description='None: each channel alone; "all": one shared fundamental; or named groups.')
    max_frames: int | None = Field(1000, ge=1, le=10_000_000,
                                   description="Decimate the returned time series to at most this.")
    max_partials: int | None = Field(None, ge=1, le=64)
    include_series: bool = Field(True, description="False: summary only, no per-frame arrays.")
    signals: Literal["pose", "channels"] = Field(
        "pose", description=(
            "pose: decompose the motion's pose signals, what retime and the filters process (each "
            "joint's rotation as a log map about its mean, the root as heading-frame velocity, "
            "height, tilt and turning rate; each answer row is named for what it holds, e.g. "
            "RightLeg.logmap_x in the row of RightLeg.Xrotation, Hips.forward_velocity in the row of "
            "Hips.Zposition, and signal_units gives its unit); channels: the motion's own channels, "
            "rotations unwrapped."))


class RetimeParams(MotionParams):
    """Change the duration, keeping the cycle, envelope and start pose (paper §5.1).

    Exactly one of ``factor`` (output/input length), ``frames`` or ``duration_s``."""

    model_config = ConfigDict(json_schema_extra={"examples": [{"motion": EXAMPLE_MOTION, "factor": 1.5, "method": "auto", "loop": False}]})

    # No upper bound here: the server's own range (CADENCE_MAX_FACTOR) answers a
    # factor above it, in its words; NaN and infinities are not numbers of it.
    factor: float | None = Field(None, gt=0, allow_inf_nan=False, description=(
        "Output length / input length. The server's range binds open retimes; a loop (built of whole "
        "cycles) may be shorter when its cycles keep 0.8-1.25x the input's pace, else a 422 names the "
        "lengths that fit."))
    frames: int | None = Field(None, ge=1, le=100_000_000, description=(
        "Output length in frames, at the output rate: `fps` when given (600 frames at fps 30 is 20 s), "
        "else the input's."))
    duration_s: float | None = Field(None, gt=0, allow_inf_nan=False, description="Output length in seconds.")
    method: Literal["auto", "lct", "lct-coefficients", "harmonic", "resample", "reparam"] = Field(
        "auto", description=(
            "auto: cyclification (the LCT's overlap-add) for a cyclic clip or a walker, else "
            "reparametrization; lct-coefficients: the paper's coefficient-domain path (forward LCT, "
            "dilated image, inverse LCT); report.path names what ran."))
    loop: bool = Field(False, description="Make the output loop seamlessly.")
    groups: dict[str, list[str]] | None = Field(None, description="Joint groups reported by the cycle analysis.")
    fps: float | None = Field(None, ge=MIN_FPS, le=MAX_FPS, allow_inf_nan=False, description=_FPS_DOC)

    @model_validator(mode="after")
    def _one_length(self) -> "RetimeParams":
        given = [n for n in ("factor", "frames", "duration_s") if getattr(self, n) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of factor, frames, duration_s"
                             + (f" (got {', '.join(given)})" if given else " (got none)"))
        return self


class Band(BaseModel):
    """A frequency band ``lo_hz ≤ f < hi_hz`` and the gain applied in it."""

    model_config = ConfigDict(extra="forbid")
    lo_hz: float = Field(ge=0, le=1e6)
    hi_hz: float = Field(gt=0, le=1e6)
    gain: float = Field(ge=-1e6, le=1e6)


_FILTER_FIELDS = {
    "equalize": {"bands", "domain", "block_length"},
    "edit_harmonics": {"gains", "phase_shifts", "groups"},
    "texture_gain": {"gain"},
}


class FilterParams(MotionParams):
    """Motion filters (paper §6; Bruderlin & Williams, Unuma, Perlin).

    ``filter`` picks one: ``"equalize"`` (band gains over the LCT, DCT or
    harmonic domain: needs ``bands``), ``"edit_harmonics"`` (per-partial
    ``gains``/``phase_shifts``, partials numbered from 1) or ``"texture_gain"``
    (``gain`` on the noise: < 1 calms, > 1 livens). Fields of another filter are
    refused. The motion's pose signals are filtered, as retime processes them
    (each joint's rotation a log map about its mean, the root's travel and
    turning as rates, integrated back), and written on the input's Euler branch."""

    model_config = ConfigDict(json_schema_extra={"examples": [
        {"motion": EXAMPLE_MOTION, "filter": "equalize", "bands": [{"lo_hz": 3.0, "hi_hz": 15.0, "gain": 0.0}]},
        {"motion": EXAMPLE_MOTION, "filter": "texture_gain", "gain": 0.5},
    ]})

    filter: Literal["equalize", "edit_harmonics", "texture_gain"]
    bands: list[Band] | None = Field(None, min_length=1, max_length=256)
    domain: Literal["lct", "dct", "harmonic"] | None = Field(None, description="equalize's domain (default lct).")
    block_length: int | None = Field(None, ge=2, le=1_000_000, description="LCT block, frames (default: one cycle).")
    gains: dict[int, float] | None = Field(None, max_length=64, description="{partial k: gain}, k from 1.")
    phase_shifts: dict[int, float] | None = Field(None, max_length=64, description="{partial k: radians}, k from 1.")
    groups: Literal["all"] | dict[str, list[str]] | None = None
    gain: float | None = Field(None, ge=-1e6, le=1e6, description="texture_gain's gain on the residual.")
    n_partials: int = Field(6, ge=1, le=64)
    method: Literal["stft", "gabor"] = "stft"
    channels: list[str] | None = Field(None, min_length=1, description=(
        "Filter only these: a rotation channel stands for its joint's rotation, the root's X or Z "
        "position for its travel, its X or Z rotation for its tilt; joints not reached pass exactly."))
    fps: float | None = Field(None, ge=MIN_FPS, le=MAX_FPS, allow_inf_nan=False, description=_FPS_DOC)

    @model_validator(mode="after")
    def _fields_of_the_filter(self) -> "FilterParams":
        given = {name for names in _FILTER_FIELDS.values() for name in names if getattr(self, name) is not None}
        foreign = sorted(given - _FILTER_FIELDS[self.filter])
        if foreign:
            raise ValueError(f"{', '.join(foreign)} do(es) not apply to filter {self.filter!r}")
        if self.filter == "equalize" and self.bands is None:
            raise ValueError("filter 'equalize' needs bands: [{lo_hz, hi_hz, gain}, ...]")
        if self.filter == "texture_gain" and self.gain is None:
            raise ValueError("filter 'texture_gain' needs gain")
        return self


# -- the registry -----------------------------------------------------------------


@dataclass(frozen=True)
class OperationResult:
    """What an operation computed: ``fields`` (JSON-able) and, for a motion
    result, the ``motion`` itself (so the endpoint can write it as BVH).

    ``result`` is the whole JSON-able answer, ``{"motion": <JSON form>,
    **fields}`` for a motion result. ``to_json(numpy=True)`` is the same answer
    with the motion's data left as a NumPy array, for orjson to encode directly
    (the same bytes, without building a list of floats first)."""

    fields: dict[str, Any]
    motion: Motion | None = None
    # Where ``motion`` holds end segments, for an output frame rate to keep
    # apart (motioncore.frame_rate.plan_frame_rate's ``ends``): a retime says
    # (RetimeResult.ends); "find": look.
    ends: Any = "find"

    @property
    def result(self) -> dict[str, Any]:
        return self.to_json()

    def to_json(self, *, numpy: bool = False) -> dict[str, Any]:
        if self.motion is None:
            return self.fields
        return {"motion": motion_json(self.motion, numpy=numpy), **self.fields}


def motion_json(motion: Motion, *, numpy: bool = False) -> dict[str, Any]:
    """``motioncore.motion_to_json(motion)``; with ``numpy``, ``data`` stays an array
    (``tests/service/test_operations.py`` checks both encode to the same bytes)."""
    if not numpy:
        return motion_to_json(motion)
    from motioncore.motion_json import skeleton_to_json

    out: dict[str, Any] = {
        "fps": motion.fps,
        "frame_time": motion.frame_time,
        "channels": list(motion.channels),
        "data": np.ascontiguousarray(motion.data),
    }
    if motion.skeleton is not None:
        out["skeleton"] = skeleton_to_json(motion.skeleton)
    return out


@dataclass(frozen=True)
class Operation:
    """One operation: its params model, ``compute`` and ``check``.

    ``check(params, *, motion, limits, thorough)`` is the one validation both
    paths run before any work: ``execute`` (the synchronous answer, and the
    job when it runs) and ``check_request`` (``Prefer: respond-async`` and
    ``POST /v1/jobs``, before answering 202). ``thorough`` adds the checks that
    cost an analysis (does the clip have a cycle?): the synchronous path
    leaves them to the core, which makes the same refusal as it computes.
    """

    name: str
    params_model: type[_Params]
    compute: Callable[..., OperationResult]
    returns_motion: bool
    takes_motion: bool = True
    summary: str = ""
    check: Callable[..., None] | None = None
    output_fps_field: str | None = None  # the params field with the output frame rate, if any
    # The params against the server's ranges (the retime's factor), before the
    # memory estimate: a factor out of range is told so, not "would need 3 GB".
    check_range: Callable[..., None] | None = None

    def run(self, params: BaseModel | Mapping[str, Any], *, store: Store, progress: Progress,
            motion: Motion | None = None, limits: Limits | None = None) -> dict[str, Any]:
        """The JSON-able result (the job contract)."""
        return self.execute(params, store=store, progress=progress, motion=motion, limits=limits).result

    def execute(self, params: BaseModel | Mapping[str, Any], *, store: Store | None, progress: Progress,
                motion: Motion | None = None, limits: Limits | None = None) -> OperationResult:
        if not isinstance(params, self.params_model):
            params = self.params_model.model_validate(dict(params), context={MOTION_ATTACHED: motion is not None})
        limits = limits or DEFAULT_LIMITS
        if self.takes_motion:
            motion = resolve_motion(params, store=store, motion=motion)
        self.check_params(params, motion=motion, limits=limits, thorough=False)
        _step(progress, 0.05)
        try:
            out = self.compute(params, motion=motion, progress=progress, limits=limits)
        except MotionValidationError as exc:
            if exc.field != "data":
                raise
            # The input was checked above: a bad "data" now is the result's (a
            # filter's gain that lifts it past the range of a motion).
            raise ParameterError(f"the result of {self.name} leaves the range of a motion: {exc}") from None
        fps = getattr(params, self.output_fps_field, None) if self.output_fps_field else None
        if fps is not None and out.motion is not None:
            out = _at_frame_rate(out.fields, out.motion, fps=fps, limits=limits, ends=out.ends,
                                 loop=bool(getattr(params, "loop", False)))
        _step(progress, 1.0)
        return out


    def check_params(self, params: BaseModel, *, motion: Motion | None, limits: Limits,
                     thorough: bool = True) -> None:
        """The server's limits and the operation's own checks (see the class docstring)."""
        if self.takes_motion:
            assert motion is not None
            limits.check_motion(motion)
        if self.check_range is not None:
            self.check_range(params, motion=motion, limits=limits)
        limits.check_memory(self.name, params, motion)
        if self.check is not None:
            self.check(params, motion=motion, limits=limits, thorough=thorough)


def _at_frame_rate(fields: dict[str, Any], motion: Motion, *, fps: float, limits: Limits,
                   ends: Any = "find", loop: bool = False) -> OperationResult:
    """The result with its motion resampled to ``fps`` (same duration), its end
    segments apart (``ends``), saying so in ``frame_rate``; a ``loop`` in equal
    steps around its period (its seam one output step too)."""
    from motioncore.frame_rate import apply_frame_rate, plan_frame_rate

    limits.check_output_frames(plan_frame_rate(motion, fps=fps, ends=None).n_frames_out,
                               what=f"the motion at {fps:g} fps")
    plan = plan_frame_rate(motion, fps=fps, ends=ends, loop=loop)
    return OperationResult({**fields, "frame_rate": frame_rate_fields(plan, motion)}, apply_frame_rate(motion, plan))


def frame_rate_fields(plan: Any, motion: Motion) -> dict[str, Any]:
    """An answer's ``frame_rate`` (``plan``: ``motion``'s ``FrameRateChange``):
    ``plan.to_dict()`` with the input's rate and duration as its Frame Time
    reads, ``input_fps = 1 / input_frame_time`` (the figure ``report.fps``
    gives: 120.00048 for ``.0083333``) and ``duration_s_in = n_frames_in ×
    input_frame_time``; and ``nominal_input_fps``, the whole rate that Frame
    Time was written for (120), at which the output instants count the input
    frames (``motioncore.frame_rate.nominal_fps``: every 4th frame at 30 fps)."""
    as_read = {"input_fps": motion.fps, "duration_s_in": motion.duration_s}
    fields: dict[str, Any] = {}
    for key, value in plan.to_dict().items():
        fields[key] = as_read.get(key, value)
        if key == "input_frame_time":  # beside the rate it is read as
            fields["nominal_input_fps"] = plan.input_fps
    return fields


def _step(progress: Progress, p: float) -> None:
    if progress(p) is False:
        raise JobCancelled(f"cancelled at progress {p:.2f}")


def _never_cancelled(p: float) -> bool:
    return True


def resolve_motion(params: BaseModel, *, store: Store | None, motion: Motion | None = None) -> Motion:
    """The motion of ``params``: ``motion`` if given, else inline, else stored."""
    if motion is not None:
        return motion
    inline = getattr(params, "motion", None)
    if inline is not None:
        try:
            return motion_from_json(inline.model_dump(exclude_none=True))
        except MotionValidationError as exc:
            exc.field = f"motion.{exc.field}" if exc.field else "motion"
            raise
    motion_id = getattr(params, "motion_id", None)
    if motion_id is None or store is None:
        raise ParameterError("no motion given", parameter="motion")
    stored = store.get_motion(motion_id)
    if stored is None:
        raise NotFound(f"no stored motion with id {motion_id!r}", motion_id=motion_id)
    return decode_stored(stored)  # motion_from_json of the payload, kept per id by the request's cache


def _subset(motion: Motion, channels: list[str] | None) -> Motion:
    """The motion restricted to ``channels`` (no skeleton then, unless all are kept)."""
    if not channels:
        return motion
    rows = motion.channel_indices(channels)
    if rows == list(range(motion.n_channels)):
        return motion
    return Motion(motion.data[rows], tuple(channels), motion.frame_time)


# -- the operations -----------------------------------------------------------------


def _cycles(params: CyclesParams, *, motion: Motion, progress: Progress, limits: Limits) -> OperationResult:
    from motioncore import detect_cycles

    analysis = detect_cycles(motion, **attributes(
        params, "groups", "track", "per_channel", "min_period_frames", "max_period_frames", "track_window_frames"))
    return OperationResult(analysis.to_dict())


def _lct(params: LctParams, *, motion: Motion, progress: Progress, limits: Limits) -> OperationResult:
    from motioncore import lct

    subset = _subset(motion, params.channels)
    source = "given"
    block_length = params.block_length
    if block_length is None:
        block_length = _lct_block_length(motion)
        source = "cycles"
        _step(progress, 0.3)
    if block_length > subset.n_frames:
        raise ParameterError(
            f"block_length {block_length} is longer than the motion ({subset.n_frames} frames)",
            parameter="block_length")
    image = lct(subset, block_length=block_length, window=params.window, kbd_alpha=params.kbd_alpha)
    return OperationResult({**image.to_dict(), "block_length_source": source})


def _lct_inverse(params: LctInverseParams, *, motion: Motion | None, progress: Progress,
                 limits: Limits) -> OperationResult:
    from motioncore import LappedCosineTransform

    n_channels = len(params.coefficients)
    n_blocks = len(params.coefficients[0])
    for c, row in enumerate(params.coefficients):
        if len(row) != n_blocks:
            raise ParameterError(f"coefficients[{c}] has {len(row)} blocks, coefficients[0] has {n_blocks}",
                                 parameter="coefficients")
        for b, block in enumerate(row):
            if len(block) != params.block_length:
                raise ParameterError(
                    f"coefficients[{c}][{b}] has {len(block)} values; block_length is {params.block_length}",
                    parameter="coefficients")
    if n_blocks == 0:
        raise ParameterError("coefficients hold no blocks", parameter="coefficients")
    capacity = n_blocks * params.block_length
    n_frames = capacity if params.n_frames is None else params.n_frames
    if n_frames > capacity:
        raise ParameterError(f"n_frames {n_frames} exceeds the image's {capacity} frames "
                             f"({n_blocks} blocks × {params.block_length})", parameter="n_frames")
    coefficients = np.asarray(params.coefficients, dtype=np.float64)
    data = LappedCosineTransform(params.block_length, window=params.window,
                                 kbd_alpha=params.kbd_alpha).inverse(coefficients, n_frames=n_frames)
    channels = params.channels if params.channels is not None else [str(i) for i in range(n_channels)]
    if len(channels) != n_channels:
        raise ParameterError(f"{len(channels)} channel names for {n_channels} coefficient rows",
                             parameter="channels")
    out = Motion(data, tuple(channels), 1.0 / params.fps)
    return OperationResult({}, out)


def _harmonics(params: HarmonicsParams, *, motion: Motion, progress: Progress, limits: Limits) -> OperationResult:
    from motioncore.filters import decompose_pose_signals
    from motioncore.harmonics import decompose_harmonics

    options = attributes(params, "method", "n_partials", "fundamental_hz", "channels", "groups")
    if params.signals == "pose":
        decomposition, units = decompose_pose_signals(motion, **options)
    else:
        decomposition = decompose_harmonics(motion, **options)
        units = tuple("deg, Euler (unwrapped)" if c.endswith("rotation") else "as given"
                      for c in decomposition.channels)
    _step(progress, 0.9)
    fields = decomposition.to_dict(
        max_frames=params.max_frames, max_partials=params.max_partials, include_series=params.include_series)
    return OperationResult({**fields, "signals": params.signals, "signal_units": list(units)})


# Frames decompose_harmonics needs (motioncore.harmonics refuses fewer): the
# harmonics operation, retime's "harmonic" method, and the filters that decompose.
HARMONIC_MIN_FRAMES = 16


def _check_harmonic_frames(motion: Motion, what: str) -> None:
    if motion.n_frames < HARMONIC_MIN_FRAMES:
        raise ParameterError(f"{what} needs at least {HARMONIC_MIN_FRAMES} frames to decompose, "
                             f"got {motion.n_frames}", parameter="data")


def _check_channels(motion: Motion, channels: list[str] | None) -> None:
    if channels:
        motion.channel_indices(channels)  # a MotionValidationError names the unknown one


def frames_at_input_rate(motion: Motion, frames: int, fps: float | None) -> int:
    """The retime's length at ``motion``'s rate whose change to ``fps`` has
    exactly ``frames`` frames (``frames`` itself when ``fps`` is None).

    The retime runs at the input's rate and its output is resampled to
    ``fps`` afterwards (``motioncore.frame_rate``: ``round(n · fps /
    input_fps)`` frames); ``frames`` counts the output's frames, at ``fps``.
    Raises ``ParameterError`` (``parameter="frames"``) when no length gives
    it (a higher rate skips counts: 30 → 120 fps gives 600 or 604, never 601),
    naming the counts next to it."""
    from motioncore.frame_rate import FrameRateChange, nominal_fps

    if fps is None:
        return frames
    in_fps = nominal_fps(motion.frame_time)
    guess = max(1, int(round(frames * in_fps / fps)))
    counts = {n: FrameRateChange(n, motion.frame_time, in_fps, float(fps)).n_frames_out
              for n in (guess - 1, guess, guess + 1) if n >= 1}
    for n, out in counts.items():
        if out == frames:
            return n
    near = sorted(set(counts.values()))
    raise ParameterError(
        f"frames={frames} at fps {fps:g}: a change from the input's {in_fps:g} fps gives "
        f"{' or '.join(str(c) for c in near)} frames near it, never {frames} (ask for one of those, "
        "or for duration_s)", parameter="frames")


def loop_frames_at_input_rate(motion: Motion, n_out: int, fps: float | None) -> int | None:
    """The length at ``motion``'s rate of a loop that is ``n_out`` frames at
    ``fps``, where the rate ratio divides it (``n_out · input_fps / fps``
    whole: 111 frames at 30 fps of a 120 fps capture → 444): its seam is then
    one output step, and, where ``fps`` is below the input's, every output
    frame is one of the loop's own (above it, 30 → 120, the frames between
    are interpolated on the loop's circle). None
    without ``fps`` or where no whole length gives it (the frame-rate change
    then samples the loop on its circle: motioncore.frame_rate)."""
    from motioncore.frame_rate import nominal_fps

    if fps is None:
        return None
    n_in = n_out * nominal_fps(motion.frame_time) / fps
    whole = round(n_in)
    return int(whole) if whole >= 2 and abs(n_in - whole) <= 1e-6 else None


def _loop_output_frames(params: RetimeParams, motion: Motion) -> int:
    """A loop's frames at ``params.fps``: the requested duration (a clip lasts
    ``n_frames / fps``, as ``Motion.duration_s`` and the frame-rate change count
    it) rounded once, at ``fps``. A factor's length is not first rounded to
    whole input frames: that second rounding could land a frame off (481
    frames at 120 fps × 2.5 is 10.021 s: 301 frames at 30 fps, where 1202
    input frames gave 300)."""
    from motioncore.frame_rate import nominal_fps

    assert params.fps is not None
    if params.frames is not None:
        return params.frames
    if params.duration_s is not None:
        return max(1, int(round(params.duration_s * params.fps)))
    duration_s = params.factor * motion.n_frames / nominal_fps(motion.frame_time)  # type: ignore[operator]
    return max(1, int(round(duration_s * params.fps)))


def _loop_frames_for_fps(params: RetimeParams, motion: Motion) -> int | None:
    """The input-rate length of a loop delivered at ``params.fps`` in
    ``_loop_output_frames`` frames: one the rate ratio divides
    (``loop_frames_at_input_rate``), else one whose change to ``fps`` has that
    many frames (sampled on its circle); None where none does (a higher rate
    skips counts: the loop then takes the requested length at the input rate)."""
    n_out = _loop_output_frames(params, motion)
    whole = loop_frames_at_input_rate(motion, n_out, params.fps)
    if whole is not None:
        return whole
    try:
        return frames_at_input_rate(motion, n_out, params.fps)
    except ParameterError:
        return None


def _check_frames_at_fps(motion: Motion, n_frames: int, fps: float | None, limits: Limits) -> None:
    """The result's ``n_frames`` (at ``motion``'s rate) changed to ``fps``
    against the server's frame limit, before any work (the same count and
    words as ``_at_frame_rate`` after it)."""
    from motioncore.frame_rate import FrameRateChange, nominal_fps

    if fps is not None:
        change = FrameRateChange(n_frames, motion.frame_time, nominal_fps(motion.frame_time), float(fps))
        limits.check_output_frames(change.n_frames_out, what=f"the motion at {fps:g} fps")


def _retime_factor(params: RetimeParams, motion: Motion) -> tuple[float, str]:
    if params.factor is not None:
        return params.factor, f"factor {params.factor:g}"
    if params.frames is not None:
        at = "" if params.fps is None else f" at {params.fps:g} fps"
        return (frames_at_input_rate(motion, params.frames, params.fps) / motion.n_frames,
                f"frames={params.frames}{at}")
    return params.duration_s * motion.fps / motion.n_frames, f"duration_s={params.duration_s:g}"


def _check_retime_range(params: RetimeParams, *, motion: Motion, limits: Limits) -> None:
    """The implied factor against the server's range. (Settings keeps the
    server's range inside the core's, motioncore.retime.FACTOR_RANGE.)"""
    factor, what = _retime_factor(params, motion)
    # A loop is built of whole cycles, not of the clip: it may be shorter than
    # the smallest factor (a 3.7 s stride loop of a 20 s take); the core
    # refuses one whose cycles would not keep their pace (SHORT_LOOP_PACE).
    if not ((params.loop or limits.min_factor <= factor) and factor <= limits.max_factor):
        head = f"{what} is" if params.factor is not None else \
            f"{what} means a factor of {factor:.4g} for {motion.n_frames} frames,"
        shorter = "; a loop may be shorter" if factor < limits.min_factor and not params.loop else ""
        raise LimitExceeded(
            f"{head} outside the factors this server accepts, [{limits.min_factor:g}, {limits.max_factor:g}] "
            f"(CADENCE_MIN_FACTOR/CADENCE_MAX_FACTOR{shorter})",
            limit_name="factor_range", limit=[limits.min_factor, limits.max_factor])


def _retime_length(params: RetimeParams, motion: Motion) -> tuple[float | None, int | None, float | None]:
    """The (factor, frames, duration_s) the core is asked for, one of them set;
    ``frames`` at the input rate. A loop delivered at fps is made in a length
    the rate ratio divides (``_loop_frames_for_fps``), so that its frames at fps
    are its own, equally spaced around its period; where none is found, the
    request's own length. The one rule for ``_check_retime`` and ``_retime``."""
    n_loop = _loop_frames_for_fps(params, motion) if params.loop and params.fps is not None else None
    if n_loop is not None:
        return None, n_loop, None
    frames = None if params.frames is None else frames_at_input_rate(motion, params.frames, params.fps)
    return params.factor, frames, params.duration_s


def _check_retime(params: RetimeParams, *, motion: Motion, limits: Limits, thorough: bool) -> None:
    # The server's own limits, before any work: the output length (the factor's
    # range is checked first, by _check_retime_range), as _retime will make it.
    factor, what = _retime_factor(params, motion)
    made_factor, made_frames, made_duration_s = _retime_length(params, motion)
    n_out = made_frames if made_frames is not None else \
        int(round(made_factor * motion.n_frames)) if made_factor is not None else \
        int(round(made_duration_s * motion.fps))  # type: ignore[operator]
    if n_out < 1:
        raise ParameterError(f"{what} gives {n_out} output frames (need ≥ 1)",
                             parameter=what.split("=")[0].split(" ")[0])
    limits.check_output_frames(max(n_out, int(math.ceil(factor * motion.n_frames))), what="the retimed motion")
    _check_frames_at_fps(motion, n_out, params.fps, limits)
    if params.method == "harmonic":
        _check_harmonic_frames(motion, "method='harmonic'")
    if thorough and params.loop and factor < limits.min_factor:  # the core's refusal, before a job is queued
        # Read off the request's cached plan (built and kept now if new): the
        # check's analysis then also serves the motion's later retimes here.
        plan = plan_for_request(motion, method=params.method, groups=params.groups, motion_id=params.motion_id)
        check_loop_length(motion, n_out=n_out, method=params.method, groups=params.groups, plan=plan)
    if thorough and params.method in ("lct", "lct-coefficients") and not has_cycle(motion, groups=params.groups):
        raise ParameterError(f"method={params.method!r} needs a cycle, and none was found in this clip",
                             parameter="method")


def _retime(params: RetimeParams, *, motion: Motion, progress: Progress, limits: Limits) -> OperationResult:
    from motioncore.retime import retime

    # A synchronous request reuses the motion's length-independent analysis
    # (service.analysis_cache; None outside one): the same answer, bit for bit.
    plan = plan_for_request(motion, method=params.method, groups=params.groups, motion_id=params.motion_id)
    factor, frames, duration_s = _retime_length(params, motion)
    # The core reports its stages (analysis, synthesis, feet: a share of its
    # work); a cancelled job stops at the next one (_step raises JobCancelled).
    result = retime(motion, factor=factor, frames=frames, duration_s=duration_s,
                    method=params.method, loop=params.loop, groups=params.groups, plan=plan,
                    progress=lambda done: _step(progress, 0.05 + 0.85 * done))
    _step(progress, 0.9)
    out = result.motion if result.motion is not None else motion.with_data(result.data)
    return OperationResult({"report": result.report.to_dict()}, out, ends=result.ends)


def _check_harmonics(params: HarmonicsParams, *, motion: Motion, limits: Limits, thorough: bool) -> None:
    _check_harmonic_frames(motion, "harmonics")
    _check_channels(motion, params.channels)
    if params.fundamental_hz is not None:
        if params.fundamental_hz >= 0.5 * motion.fps:
            raise ParameterError(f"fundamental_hz must be in (0, {0.5 * motion.fps:g}) Hz, got "
                                 f"{params.fundamental_hz!r}", parameter="fundamental_hz")
        if motion.fps / params.fundamental_hz > motion.n_frames:
            raise ParameterError(f"fundamental_hz={params.fundamental_hz:g} gives a period longer than the "
                                 f"clip ({motion.n_frames} frames)", parameter="fundamental_hz")


def _check_filter(params: FilterParams, *, motion: Motion, limits: Limits, thorough: bool) -> None:
    _check_channels(motion, params.channels)
    _check_frames_at_fps(motion, motion.n_frames, params.fps, limits)
    if params.filter != "equalize" or params.domain == "harmonic":
        _check_harmonic_frames(motion, f"filter {params.filter!r}")
    if params.block_length is not None and params.block_length > motion.n_frames:
        raise ParameterError(f"block_length {params.block_length} is longer than the motion "
                             f"({motion.n_frames} frames)", parameter="block_length")


def _check_lct(params: LctParams, *, motion: Motion, limits: Limits, thorough: bool) -> None:
    _check_channels(motion, params.channels)
    if params.block_length is not None and params.block_length > motion.n_frames:
        raise ParameterError(f"block_length {params.block_length} is longer than the motion "
                             f"({motion.n_frames} frames)", parameter="block_length")
    if thorough and params.block_length is None:
        _lct_block_length(motion)


def _lct_block_length(motion: Motion) -> int:
    """One fundamental period in frames (the default LCT block), or a 422."""
    from motioncore import detect_cycles

    analysis = detect_cycles(motion, track=False, per_channel=False)
    if not math.isfinite(analysis.period_frames):
        raise ParameterError(
            "no fundamental cycle was found to size the blocks; give block_length (frames)",
            parameter="block_length")
    return max(2, int(round(analysis.period_frames)))


def _check_lct_inverse(params: LctInverseParams, *, motion: Motion | None, limits: Limits, thorough: bool) -> None:
    n_channels = len(params.coefficients)
    if n_channels > limits.max_channels:
        raise LimitExceeded(f"{n_channels} coefficient rows; this server accepts at most {limits.max_channels}",
                            limit_name="max_channels", limit=limits.max_channels)
    limits.check_output_frames(len(params.coefficients[0]) * params.block_length, what="the image")


def _filter(params: FilterParams, *, motion: Motion, progress: Progress, limits: Limits) -> OperationResult:
    from motioncore import filters

    common = {"channels": params.channels}
    if params.filter == "equalize":
        data = filters.equalize(
            motion, bands=[(b.lo_hz, b.hi_hz, b.gain) for b in params.bands or []],
            domain=params.domain or "lct", block_length=params.block_length,
            n_partials=params.n_partials, method=params.method, **common)
    elif params.filter == "edit_harmonics":
        data = filters.edit_harmonics(
            motion, gains=params.gains, phase_shifts=params.phase_shifts, groups=params.groups,
            n_partials=params.n_partials, method=params.method, **common)
    else:
        data = filters.texture_gain(motion, gain=params.gain, n_partials=params.n_partials,
                                    method=params.method, **common)
    _step(progress, 0.9)
    out = motion.with_data(data)
    report = {"filter": params.filter, "n_frames": out.n_frames,
              "channels": params.channels if params.channels is not None else list(motion.channels),
              # What was filtered: the pose signals (motioncore.filters), not the Euler channels.
              "signals": "pose"}
    if params.filter == "equalize":
        report["domain"] = params.domain or "lct"
    return OperationResult({"report": report}, out)


def _registry() -> dict[str, Operation]:
    ops = [
        Operation("cycles", CyclesParams, _cycles, returns_motion=False,
                  summary="Fundamental cycle: whole skeleton, per channel, per group, and over time"),
        Operation("lct", LctParams, _lct, returns_motion=False,
                  summary="Lapped Cosine Transform: the time × frequency image", check=_check_lct),
        Operation("lct_inverse", LctInverseParams, _lct_inverse, returns_motion=True, takes_motion=False,
                  summary="Inverse LCT: an (edited) image back to a motion", check=_check_lct_inverse,
                  output_fps_field="output_fps"),
        Operation("harmonics", HarmonicsParams, _harmonics, returns_motion=False,
                  summary="Harmonic decomposition: partials, trend, noise, explained variance",
                  check=_check_harmonics),
        Operation("retime", RetimeParams, _retime, returns_motion=True,
                  summary="Retime: change the duration (factor, frames or seconds), optionally looping",
                  check=_check_retime, output_fps_field="fps", check_range=_check_retime_range),
        Operation("filter", FilterParams, _filter, returns_motion=True,
                  summary="Motion filters: band equaliser, per-harmonic gain/phase, texture gain",
                  check=_check_filter, output_fps_field="fps"),
    ]
    return {op.name: op for op in ops}


OPERATIONS: Mapping[str, Operation] = _registry()


def get_operation(name: str) -> Operation:
    try:
        return OPERATIONS[name]
    except KeyError:
        raise NotFound(f"no operation {name!r}; known: {', '.join(sorted(OPERATIONS))}") from None


def check_request(op: Operation, params: Mapping[str, Any] | BaseModel, *, store: Store | None,
                  limits: Limits, motion: Motion | None = None) -> BaseModel:
    """Every check the synchronous call makes before it works, for a request
    about to be accepted as a job (``Prefer: respond-async``, ``POST /v1/jobs``):
    the params model, the motion resolvable, the server's limits and the
    operation's own checks, thorough ones included (``Operation.check``).
    Returns the validated params.

    Raises a pydantic ValidationError, a motioncore error or a ProblemException
    (all mapped to problem+json by ``service.errors``)."""
    model = params if isinstance(params, op.params_model) else op.params_model.model_validate(
        dict(params), context={MOTION_ATTACHED: motion is not None})  # type: ignore[arg-type]
    if op.takes_motion:
        motion = resolve_motion(model, store=store, motion=motion)
    op.check_params(model, motion=motion, limits=limits, thorough=True)
    return model


def validate_params(name: str, params: Mapping[str, Any], *, store: Store | None, settings: Settings) -> BaseModel:
    """Check a job before it is queued (``POST /v1/jobs``): :func:`check_request`."""
    return check_request(get_operation(name), params, store=store, limits=Limits.from_settings(settings))


def run_operation(name: str, params: Mapping[str, Any] | BaseModel, *, store: Store | None = None,
                  progress: Progress = _never_cancelled, limits: Limits | None = None) -> dict[str, Any]:
    """Run one operation by name (sync; used by the CLI on the local core)."""
    return get_operation(name).run(params, store=store, progress=progress, limits=limits)  # type: ignore[arg-type]
