"""Retiming quality: our methods beside resampling, tiling and audio time-stretchers.

Measures as ../shared/GUIDE.md "Measuring retiming quality" says, per channel
(rotations unwrapped, the ROOT trend removed, so a walker is measured on its
bounce and sway), over synthetic cases and the cyclic corpus clips (MANIFEST
motion_type walk / run / jog), at factors 0.5, 2 and 3.3, and prints the
median and 90th percentile of every figure with a PASS/FAIL per bar for our
methods. Baselines, all given the same continuous signals:

- ``resample``  plain time scaling (linear interpolation) to the same length;
- ``tile``      copies of the first cycle (rounded to whole frames) laid end to end;
- ``wsola``     pytsmod WSOLA, window one cycle, synthesis hop half of it,
  tolerance half a cycle;
- ``pv``        pytsmod phase vocoder, window four cycles, hop one cycle;
- ``librosa``   librosa phase vocoder (``effects.time_stretch``), n_fft four
  cycles, hop one cycle;
- ``rubberband`` pyrubberband, only when importable (otherwise listed as skipped).

Audio tools pad with zeros, so each channel's mean is removed before and
added back after. Measurement choices (stated, not hidden): channels whose
range is below 0.5 (degrees, or the file's length unit) are flat and left
out; the period error is taken only where both clips hold two detected
cycles (YIN cannot see a period otherwise), over time-matched 4-s windows
(median over the windows per channel: a capture whose pace changes has no one
period, and YIN over a whole 20-s jog returned an 8-s lag; the lag range is half
a window, 2 s, so resampling ×3.3 of a long clip, a period beyond it, counts as
n/a rather than as its error of 2.3); Welch segments for the spectral
distance are one detected cycle long (the cycle's harmonics fall on bins; a
fixed 256-frame segment gives one or two segments on a 300-frame clip, and
its estimate disagrees with itself between the two halves of an untouched
clip by more than any bar); the envelope window is one detected cycle (a clip shorter than two windows
has one envelope value, its RMS: see ``quality.envelope_error``); a leading
T-pose frame (CMU) and a trailing frozen pose after a jump (the PFNN jog's last
4 s) are data defects, dropped with a note. Beside the tables, two references
measured on the inputs alone (no retime): the per-channel spread of YIN periods
around the skeleton's median (what one period for the whole skeleton scores), and
the envelope error of each input against itself shifted a quarter and half a
cycle (real cycles differ; a retime that repeats whole cycles is out of step with
x at s·t by up to half a cycle). Our methods: ``lct`` (forced LCT dilation), ``auto`` (what
the service runs) and ``harmonic`` (eq. (3), the harmonics engineer's).
Loop mode (``lct``, ``loop=True``) is measured on every cyclic corpus clip.

Pose space (issue 12, GUIDE part 2; ``--section pose``): every MANIFEST
walk/run/jog clip by name, at ×0.5, ×2 and ×3.3, open and loop, posed by
forward kinematics (``motioncore.pose_quality``): ``auto``, ``lct`` and
``harmonic``, beside ``resample`` (linear, on the unwrapped channels) and
pytsmod ``wsola`` (window one cycle, on the unwrapped channels), all measured
in pose space; the baselines have no loop mode (their loop cells are left
out). A table per clip and factor, then the issue's "Done when" bars with our
figure and PASS/FAIL. ``--yardstick`` also writes every cell of
``--yardstick-methods`` (default ``auto``) as BVH, runs
``../shared/yardstick/posemetrics.py`` on it, prints both figures and then the
worst disagreement per figure (where ours differs by design, and why: the
header of ``bench/retime_quality_pose.py``).

Run:  .venv/bin/python bench/retime_quality.py  [--quick] [--section channel|pose|all]
      [--yardstick [--yardstick-methods auto lct …]] [--clips NAME …] [--methods M …] [--corpus DIR]
Not run in CI (a few minutes; ``--quick``: four clips, about two minutes; the full pose section about five).
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from motioncore import (
    Motion,
    ParameterError,
    detect_cycles,
    read_bvh,
    retime,
    split_root_translation,
    unwrap_rotations,
)
from motioncore import quality as q
from motioncore.reparam import resample_linear

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_CORPUS = Path(os.environ.get("CADENCE_CORPUS", ROOT.parent / "shared" / "corpus"))
FACTORS = (0.5, 2.0, 3.3)
OURS = ("lct", "auto", "harmonic")
BASELINES = ("resample", "tile", "wsola", "pv", "librosa", "rubberband")
FPS_SYNTH = 120.0

# (figure, median bar, p90 bar); None = no bar on that statistic.
BARS = {
    "exact_length": (1.0, 1.0),
    "period_error": (0.005, 0.05),
    "jump_ratio": (1.02, 1.3),
    "acceleration_ratio": (1.05, 2.0),
    "overshoot": (None, 0.02),
    "spectral_distance": (0.005, 0.03),
    "envelope_error": (0.1, 0.4),
}
FIGURES = tuple(BARS) + ("phase_coupling",)
# Period error: YIN over windows of this many seconds of x, each against the
# window of y of the same length at s times its centre (whole clips when shorter).
# Lags up to half a window (2 s) cover the slowest corpus stride (1.9 s).
PERIOD_WINDOW_S = 4.0
# A channel whose range is below this (degrees, or the file's length unit) is
# treated as flat and left out of every figure.
ACTIVE_RANGE = 0.5


@dataclass
class Clip:
    name: str
    group: str  # "synthetic" or "corpus"
    x: np.ndarray  # continuous signals (n_channels, n_frames)
    fps: float
    period_frames: float
    motion: Motion | None = None
    pairs: list[tuple[int, int]] = field(default_factory=list)
    confidence: float = 1.0
    one_cycle: bool = False  # detect_cycles found the clip's own seam (a loopable asset)


# ---------------------------------------------------------------------------
# inputs
# ---------------------------------------------------------------------------
def continuous(data: np.ndarray, motion: Motion | None, reference: np.ndarray | None = None
               ) -> np.ndarray:
    """Unwrapped rotations, the input's ROOT trend line removed (what every figure sees).

    The trend is the *input's* least-squares line (``motion``'s), evaluated at
    the frames of ``data``: for a retimed clip that is exactly the line the
    retime extended, so what is left is the retimed residual.
    """
    if motion is None:
        return np.asarray(data, dtype=np.float64)
    out = unwrap_rotations(data, motion.channels)
    out -= _root_split(motion).trend_frames(out.shape[1])
    if reference is not None:
        rot = np.array([c.endswith("rotation") for c in motion.channels])
        # Same 360° branch as the input (unwrapping starts from the first frame).
        out[rot] += 360.0 * np.round((reference[rot, :1] - out[rot, :1]) / 360.0)
    return out


def _root_split(motion: Motion):
    """The ROOT trend as retime takes it: the ROOT's line, or, under a static ROOT
    (Bandai-Namco's joint_Root), the first joint whose position moves."""
    split = split_root_translation(motion)
    if split.rows.size == 0 or np.ptp(motion.data[split.rows], axis=1).max() <= 0:
        for i, name in enumerate(motion.channels):
            joint, _, kind = name.rpartition(".")
            if kind.endswith("position") and np.ptp(motion.data[i]) > 0:
                return split_root_translation(motion, joints=[joint])
    return split


def synthetic_clips(rng: np.random.Generator) -> list[Clip]:
    clips = []
    t = np.arange(600)
    clips.append(Clip("sine P=37.3", "synthetic", np.sin(2 * np.pi * t / 37.3)[None, :],
                      FPS_SYNTH, 37.3))
    t = np.arange(800)
    rows = []
    for _ in range(8):
        ph = rng.uniform(0, 2 * np.pi, 3)
        amp = np.array([1.0, 0.4, 0.15]) * rng.uniform(0.5, 2.0)
        s = sum(a * np.sin(2 * np.pi * (k + 1) * t / 97.3 + p) for k, (a, p) in
                enumerate(zip(amp, ph)))
        rows.append(s + 0.05 * np.std(s) * rng.standard_normal(t.size))
    clips.append(Clip("harmonics+5% noise P=97.3", "synthetic", np.stack(rows), FPS_SYNTH, 97.3))
    t = np.arange(900)
    pend = (1.0 - t / (1.15 * t.size)) ** 2 * np.cos(2 * np.pi * t / 45.5)
    clips.append(Clip("pendulum with friction P=45.5", "synthetic", pend[None, :], FPS_SYNTH, 45.5))
    t = np.arange(700)
    left = np.sin(2 * np.pi * t / 52.9)
    right = np.sin(2 * np.pi * t / 52.9 - 2 * np.pi * 0.3) + 0.2 * np.sin(4 * np.pi * t / 52.9)
    clips.append(Clip("coupled pair P=52.9", "synthetic", np.stack([left, right]), FPS_SYNTH, 52.9,
                      pairs=[(0, 1)]))
    return clips


def _hip_pairs(channels: tuple[str, ...], x: np.ndarray) -> list[tuple[int, int]]:
    """(left, right) upper-leg rotation channels, the most active axis."""
    def joint(name: str) -> str:
        return name.rpartition(".")[0].split(":")[-1].lower()

    for left_word, right_word in (("leftupleg", "rightupleg"), ("lefthip", "righthip"),
                                  ("leftthigh", "rightthigh"), ("lthigh", "rthigh")):
        left = [i for i, c in enumerate(channels) if joint(c) == left_word and "rotation" in c]
        right = [i for i, c in enumerate(channels) if joint(c) == right_word and "rotation" in c]
        if left and right and len(left) == len(right):
            k = int(np.argmax([x[i].var() for i in left]))
            return [(left[k], right[k])]
    return []


def _frozen_tail(x: np.ndarray) -> int | None:
    """The first frame of a frozen tail after a jump, or None.

    A jump: a step that more than a quarter of the moving channels take at
    more than 3× their 99th-percentile step. Frozen: after it, no moving
    channel steps by more than a hundredth of its range.
    """
    n = x.shape[1]
    moving = np.ptp(x, axis=1) >= ACTIVE_RANGE
    if n < 20 or not moving.any():
        return None
    xm = x[moving]
    steps = np.abs(np.diff(xm, axis=1))
    big = (steps > 3 * np.percentile(steps, 99, axis=1, keepdims=True)).mean(axis=0) > 0.25
    for t in np.flatnonzero(big):
        if t < 0.9 * n or t + 2 >= n:
            continue
        # The jump may take a few frames: the tail starts where stillness does.
        for start in range(t + 1, min(n - 2, t + 10)):
            after = np.abs(np.diff(xm[:, start:], axis=1)).max(axis=1)
            if np.all(after <= 0.01 * np.ptp(xm, axis=1)):
                return int(t + 1)
    return None


def trimmed(motion: Motion) -> tuple[Motion, np.ndarray, list[str]]:
    """The clip without its data defects, its continuous channels, and what was dropped.

    CMU (cgspeed) files start with one T-pose frame: a jump no motion makes.
    Left in, it would be the largest step of the input and every jump ratio
    would be measured against it. The same defect at the other end: the PFNN
    jog jumps, at frame 2325, into a pose it then holds for its last 4 s (the
    capture was reset): cut at a jump in the last tenth of the clip after
    which the moving channels stand still.
    """
    notes: list[str] = []
    x = continuous(motion.data, motion)
    if motion.n_frames > 3:
        first = np.abs(x[:, 1] - x[:, 0])
        rest = np.abs(np.diff(x[:, 1:], axis=1)).max(axis=1)
        moving = np.ptp(x[:, 1:], axis=1) >= ACTIVE_RANGE
        if moving.any() and np.mean(first[moving] > 3 * rest[moving]) > 0.25:
            motion = motion.with_data(motion.data[:, 1:])
            x = continuous(motion.data, motion)
            notes.append("frame 0 is a T-pose outlier; dropped")
        tail = _frozen_tail(x)
        if tail is not None:
            notes.append(f"frames {tail}…{motion.n_frames - 1} are a frozen pose after a jump; dropped")
            motion = motion.with_data(motion.data[:, :tail])
            x = continuous(motion.data, motion)
    return motion, x, notes


def corpus_clips(corpus: Path) -> tuple[list[Clip], list[str]]:
    manifest = corpus / "MANIFEST.tsv"
    if not manifest.is_file():
        return [], [f"corpus not found at {corpus}"]
    clips, notes = [], []
    with open(manifest, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f, delimiter="\t"))
    for row in rows:
        kind = row["motion_type"].split("(")[0].lower()
        if not any(w in kind for w in ("walk", "run", "jog")):
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            motion = read_bvh(corpus / row["local_file"])
        motion, x, trim_notes = trimmed(motion)
        notes += [f"{row['local_file']}: {n}" for n in trim_notes]
        try:
            analysis = detect_cycles(motion, track=False, per_channel=False)
            period, confidence = analysis.period_frames, analysis.confidence
            one_cycle = analysis.period_source == "seam"
        except ParameterError:
            period, confidence, one_cycle = float("nan"), 0.0, False
        if not math.isfinite(period):
            notes.append(f"{row['local_file']}: no cycle detected; skipped")
            continue
        clips.append(Clip(row["local_file"], "corpus", x, motion.fps, float(period), motion,
                          _hip_pairs(motion.channels, x), float(confidence), one_cycle))
    return clips, notes


# ---------------------------------------------------------------------------
# methods
# ---------------------------------------------------------------------------
def _even(n: float) -> int:
    return max(4, int(2 * round(n / 2)))


def _audio(fn, x: np.ndarray, *, per_channel: bool = False) -> np.ndarray:
    mean = x.mean(axis=1, keepdims=True)
    if per_channel:
        # pytsmod guesses the channel axis from the shape (a 31-frame clip of
        # 294 channels would be read transposed): hand it one 1-D channel at a time.
        return np.stack([np.asarray(fn(row), dtype=np.float64) for row in x - mean]) + mean
    return np.asarray(fn(x - mean), dtype=np.float64) + mean


def run_method(method: str, clip: Clip, factor: float, *, loop: bool = False) -> np.ndarray:
    """The continuous output of ``method``; raises LookupError when it is not available."""
    n_out = int(round(factor * clip.x.shape[1]))
    period = clip.period_frames
    if method in OURS:
        source = clip.motion if clip.motion is not None else clip.x
        kwargs = {} if clip.motion is not None else {"fps": clip.fps}
        result = retime(source, factor=factor, method=method, loop=loop, **kwargs)
        return continuous(result.data, clip.motion, clip.x)
    if method == "resample":
        return resample_linear(clip.x, n_frames_out=n_out)
    if method == "tile":
        cycle = max(1, int(round(period)))
        return clip.x[:, np.arange(n_out) % min(cycle, clip.x.shape[1])]
    if method == "wsola":
        import pytsmod

        win = _even(period)
        return _audio(lambda s: pytsmod.wsola(s, factor, win_size=win, syn_hop_size=win // 2,
                                              tolerance=win // 2), clip.x, per_channel=True)
    if method == "pv":
        import pytsmod

        win = _even(4 * period)
        return _audio(lambda s: pytsmod.phase_vocoder(s, factor, win_size=win,
                                                      syn_hop_size=max(1, int(round(period)))),
                      clip.x, per_channel=True)
    if method == "librosa":
        import librosa

        n_fft = _even(4 * period)
        return _audio(lambda s: librosa.effects.time_stretch(
            s, rate=1.0 / factor, n_fft=n_fft, hop_length=max(1, int(round(period)))), clip.x)
    if method == "rubberband":
        try:
            import pyrubberband  # noqa: F401
        except ImportError:
            raise LookupError("pyrubberband is not installed") from None
        import pyrubberband as pyrb

        sr = int(round(clip.fps))
        return _audio(lambda s: np.stack([pyrb.time_stretch(c, sr, 1.0 / factor) for c in s]),
                      clip.x)
    raise LookupError(method)


def run_loop(clip: Clip, factor: float) -> np.ndarray:
    """lct in loop mode, continuous, with the ROOT trend the retime reports removed.

    A loop's root travel is not looped (the game applies it at the reported
    velocity); the seam is measured on what repeats. The input's own line
    (``continuous``) is the right trend only when the retime kept its
    velocity: a one-cycle clip keeps its travel per cycle instead, and the
    difference of the two lines, accumulated over the loop, would be counted
    as a seam step.
    """
    source = clip.motion if clip.motion is not None else clip.x
    kwargs = {} if clip.motion is not None else {"fps": clip.fps}
    result = retime(source, factor=factor, method="lct", loop=True, **kwargs)
    y = continuous(result.data, clip.motion, clip.x)
    if clip.motion is not None and result.report.root_velocity_per_s:
        split = _root_split(clip.motion)
        t_s = np.arange(y.shape[1]) * clip.motion.frame_time
        index = {name: i for i, name in enumerate(clip.motion.channels)}
        for name, velocity in result.report.root_velocity_per_s.items():
            i = index[name]
            y[i] -= (velocity - split.velocity_per_s[i]) * t_s
    return y


# ---------------------------------------------------------------------------
# figures
# ---------------------------------------------------------------------------
def active_rows(x: np.ndarray) -> np.ndarray:
    """Channels that move: a range of at least ACTIVE_RANGE (degrees or file units).

    Flatter channels (a finger at rest, a constant offset) are sensor noise;
    their ratios and spectra say nothing about the retime.
    """
    return np.ptp(x, axis=1) >= ACTIVE_RANGE


def figures(clip: Clip, y: np.ndarray, factor: float) -> dict[str, np.ndarray]:
    x = clip.x
    ok = active_rows(x)
    xs, ys = x[ok], y[ok]
    n_target = int(round(factor * x.shape[1]))
    period = clip.period_frames
    # YIN sees a period only in a clip that holds two of them. Local windows
    # (PERIOD_WINDOW_S, time-matched in x and y): a long capture whose pace
    # changes has no single period, and YIN over all of it picks whatever lag
    # repeats best (an 8-s "period" on the PFNN jog).
    if min(x.shape[1], y.shape[1]) >= 2 * period:
        period_err = q.local_period_error(xs, ys,
                                          window_frames=int(round(PERIOD_WINDOW_S * clip.fps)))
    else:
        period_err = np.full(xs.shape[0], np.nan)
    seg = int(np.clip(round(period), 8, min(x.shape[1], y.shape[1])))
    out = {
        "exact_length": np.full(xs.shape[0], float(y.shape[1] == n_target)),
        "period_error": period_err,
        "jump_ratio": q.jump_ratio(xs, ys),
        "acceleration_ratio": q.acceleration_ratio(xs, ys),
        "overshoot": q.overshoot(xs, ys),
        "spectral_distance": q.spectral_distance(xs, ys, nperseg=seg),
        "envelope_error": q.envelope_error(xs, ys, window_frames=period),
    }
    lags = []
    for a, b in clip.pairs:
        try:
            lags.append(abs(q.phase_coupling_change(x[a], x[b], y[a], y[b],
                                                    period_frames_x=period)))
        except ParameterError:
            lags.append(np.nan)
    out["phase_coupling"] = np.array(lags)
    return out


def _fmt(v: float) -> str:
    if not math.isfinite(v):
        return "n/a"
    if abs(v) >= 100:
        return f"{v:.0f}"
    if abs(v) >= 1:
        return f"{v:.3f}"
    return f"{v:.4f}"


def _verdict(fig: str, med: float, p90: float) -> str:
    bar_med, bar_p90 = BARS[fig]
    ok = True
    if fig == "exact_length":
        ok = med >= 1.0 and p90 >= 1.0 and math.isfinite(med)
    else:
        if bar_med is not None:
            ok &= math.isfinite(med) and med <= bar_med
        if bar_p90 is not None:
            ok &= math.isfinite(p90) and p90 <= bar_p90
    return "PASS" if ok else "FAIL"


def print_table(title: str, pooled: dict[str, dict[str, list[np.ndarray]]], methods: list[str]
                ) -> dict[str, dict[str, str]]:
    print(f"\n== {title}: per channel, median / p90 (n channels) ==")
    width = 19
    print(f"{'figure':20s}" + "".join(f"{m:>{width}s}" for m in methods))
    verdicts: dict[str, dict[str, str]] = {}
    for fig in FIGURES:
        cells = []
        for m in methods:
            vals = pooled.get(m, {}).get(fig, [])
            arr = np.concatenate(vals) if vals else np.array([])
            arr = arr[np.isfinite(arr)]
            if arr.size == 0:
                cells.append("—")
                continue
            if fig == "exact_length":
                cells.append(f"{100 * arr.mean():.0f}%")
                med = p90 = float(arr.min())
            else:
                med, p90 = float(np.median(arr)), float(np.percentile(arr, 90))
                cells.append(f"{_fmt(med)}/{_fmt(p90)}")
            if fig in BARS and m in OURS:
                verdicts.setdefault(m, {})[fig] = _verdict(fig, med, p90)
        print(f"{fig:20s}" + "".join(f"{c:>{width}s}" for c in cells))
    bar_text = {f: ("100%/100%" if f == "exact_length" else
                    f"{'' if b[0] is None else b[0]}/{b[1]}") for f, b in BARS.items()}
    for m in methods:
        if m in verdicts:
            line = ", ".join(f"{f} {verdicts[m][f]} (bar {bar_text[f]})" for f in BARS
                             if f in verdicts[m])
            print(f"  bars [{m}]: {line}")
    return verdicts


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--corpus", type=Path, default=DEFAULT_CORPUS)
    parser.add_argument("--quick", action="store_true",
                        help="channel section: ours, resample and tile only; pose section: four clips")
    parser.add_argument("--section", choices=("channel", "pose", "all"), default="all")
    parser.add_argument("--yardstick", action="store_true",
                        help="pose section: check every cell of --yardstick-methods against "
                             "../shared/yardstick/posemetrics.py and print the worst disagreement per figure")
    parser.add_argument("--yardstick-methods", nargs="+", default=("auto",),
                        help="pose section: the methods whose cells --yardstick checks (default: auto)")
    parser.add_argument("--clips", nargs="+", default=(),
                        help="pose section: only clips whose name contains one of these")
    parser.add_argument("--methods", nargs="+", default=(),
                        help="pose section: only these methods (baselines included by name)")
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore")
    start = time.perf_counter()
    if args.section in ("pose", "all"):
        from retime_quality_pose import run_pose_section

        run_pose_section(args.corpus, quick=args.quick, yardstick=args.yardstick,
                         clips=args.clips, methods=args.methods,
                         yardstick_methods=args.yardstick_methods)
        if args.section == "pose":
            print(f"total {time.perf_counter() - start:.0f} s")
            return 0
    rng = np.random.default_rng(7)
    clips = synthetic_clips(rng)
    corpus, notes = corpus_clips(args.corpus)
    clips += corpus
    methods = list(OURS) + ["resample", "tile"]
    if not args.quick:
        methods += ["wsola", "pv", "librosa", "rubberband"]
    pooled: dict[str, dict[str, dict[str, list[np.ndarray]]]] = {"synthetic": {}, "corpus": {},
                                                                  "detected": {}}
    per_clip: dict[str, dict[str, list[np.ndarray]]] = {}
    skipped: dict[str, list[str]] = {}
    seconds: dict[str, float] = {}
    for clip in clips:
        for factor in FACTORS:
            for m in methods:
                t0 = time.perf_counter()
                try:
                    y = run_method(m, clip, factor)
                except (LookupError, ParameterError) as exc:
                    skipped.setdefault(m, []).append(f"{clip.name} ×{factor}: {exc}")
                    continue
                except Exception as exc:  # a peer that breaks on this input
                    if m in OURS:
                        raise
                    skipped.setdefault(m, []).append(
                        f"{clip.name} ×{factor}: {type(exc).__name__}: {exc}")
                    continue
                seconds[m] = seconds.get(m, 0.0) + time.perf_counter() - t0
                for fig, vals in figures(clip, y, factor).items():
                    pooled[clip.group].setdefault(m, {}).setdefault(fig, []).append(vals)
                    if clip.group == "corpus" and clip.confidence >= 0.5:
                        pooled["detected"].setdefault(m, {}).setdefault(fig, []).append(vals)
                    if m == "lct":
                        per_clip.setdefault(clip.name, {}).setdefault(fig, []).append(vals)
    print(f"retime quality — {len(clips)} clips ({len(corpus)} corpus), factors {FACTORS}")
    for n in notes:
        print(f"  note: {n}")
    for clip in corpus:
        print(f"  {clip.name}: {clip.x.shape[1]} frames, {clip.x.shape[0]} channels "
              f"({int(active_rows(clip.x).sum())} active), period {clip.period_frames:.1f} frames, "
              f"{clip.x.shape[1] / clip.period_frames:.1f} cycles, confidence {clip.confidence:.2f}")
    all_pooled: dict[str, dict[str, list[np.ndarray]]] = {}
    for group in (pooled["synthetic"], pooled["corpus"]):  # "detected" is a subset of corpus
        for m, figs in group.items():
            for fig, vals in figs.items():
                all_pooled.setdefault(m, {}).setdefault(fig, []).extend(vals)
    print_table("synthetic", pooled["synthetic"], methods)
    print_table("cyclic corpus clips (MANIFEST walk/run/jog)", pooled["corpus"], methods)
    detected = print_table("corpus clips detect_cycles calls cyclic (confidence ≥ 0.5)",
                           pooled["detected"], methods)
    verdicts = print_table("all", all_pooled, methods)

    print("\n== how the period figure reads real clips: YIN per channel of x against the")
    print("  skeleton's median YIN period, same windows as the period error (no retime: what a")
    print("  retime that gives the whole skeleton one period, as it must, scores about this) ==")
    spread: dict[str, list[np.ndarray]] = {}
    for clip in clips:
        ok = active_rows(clip.x)
        n_x = clip.x.shape[1]
        if n_x < 2 * clip.period_frames or not ok.any():
            continue
        width = min(n_x, int(round(PERIOD_WINDOW_S * clip.fps)))
        starts = list(range(0, n_x - width + 1, max(1, width // 2)))
        errs = []
        for a in starts:
            per = q.yin_period(clip.x[ok, a : a + width], max_period=width / 2.0).period_frames
            errs.append(np.abs(per / np.nanmedian(per) - 1.0) if np.isfinite(per).any()
                        else per)
        spread.setdefault(clip.group, []).append(np.nanmedian(np.stack(errs), axis=0))
        if clip.group == "corpus" and clip.confidence >= 0.5:
            spread.setdefault("detected", []).append(spread["corpus"][-1])
    for group, vals in spread.items():
        arr = np.concatenate(vals)
        arr = arr[np.isfinite(arr)]
        if arr.size:
            label = "corpus, detect_cycles calls cyclic" if group == "detected" else group
            print(f"  {label:10s} period spread median {_fmt(float(np.median(arr)))}, "
                  f"p90 {_fmt(float(np.percentile(arr, 90)))} ({len(vals)} clips)")

    print("\n== how the envelope figure reads real clips: each input against itself shifted ==")
    print("  (no retime at all: the figure's sensitivity to a time misalignment of a quarter")
    print("  and a half cycle; real cycles differ from one another, and a retime that repeats")
    print("  or skips whole cycles is out of step with x at s·t by up to half a cycle)")
    for frac in (0.25, 0.5):
        floor: dict[str, list[np.ndarray]] = {}
        for clip in clips:
            shift = max(1, int(round(frac * clip.period_frames)))
            half = int(round(clip.period_frames / 2))
            ok = active_rows(clip.x)
            if clip.x.shape[1] - half < 2 * clip.period_frames or not ok.any():
                continue
            env = q.envelope_error(clip.x[ok, shift:], clip.x[ok, :-shift],
                                   window_frames=clip.period_frames)
            floor.setdefault(clip.group, []).append(env)
        for group, vals in floor.items():
            arr = np.concatenate(vals)
            arr = arr[np.isfinite(arr)]
            if arr.size:
                print(f"  shift {frac:.2f} cycle, {group:10s} envelope error median "
                      f"{_fmt(float(np.median(arr)))}, p90 {_fmt(float(np.percentile(arr, 90)))} "
                      f"({len(vals)} clips)")

    print("\n== lct per clip, all factors pooled: median / p90 ==")
    short = ("period_error", "jump_ratio", "acceleration_ratio", "overshoot",
             "spectral_distance", "envelope_error")
    print(f"  {'clip':44s} " + " ".join(f"{f[:12]:>15s}" for f in short))
    for name, figs in per_clip.items():
        cells = []
        for f in short:
            arr = np.concatenate(figs[f])
            arr = arr[np.isfinite(arr)]
            cells.append("n/a" if arr.size == 0 else
                         f"{_fmt(float(np.median(arr)))}/{_fmt(float(np.percentile(arr, 90)))}")
        print(f"  {name:44s} " + " ".join(f"{c:>15s}" for c in cells))

    print("\n== loop mode (lct, loop=True): seam step / largest ordinary step, per clip ==")
    loop_ok = True
    for clip in corpus:
        cells = []
        for factor in FACTORS:
            try:
                y = run_loop(clip, factor)
            except ParameterError as exc:
                cells.append(f"×{factor}: n/a ({str(exc)[:40]})")
                loop_ok = False
                continue
            seam = q.loop_seam(y[active_rows(clip.x)])
            worst = float(np.nanmax(seam.step_ratio))
            vel = float(np.nanpercentile(seam.velocity_change_ratio, 90))
            loop_ok &= worst <= 1.1
            cells.append(f"×{factor}: max {worst:.3f}, vel-change p90 {vel:.2f}")
        print(f"  {clip.name:44s} " + "; ".join(cells))
        if clip.one_cycle:
            # The asset is itself a loop: its own seam, played as it is, is the
            # reference for what its content puts at that phase (a toe snapping
            # back across the seam is content, not a seam the retime made).
            own = q.loop_seam(clip.x[active_rows(clip.x)])
            print(f"  {'':44s} (input played as a loop: max {float(np.nanmax(own.step_ratio)):.3f}, "
                  f"vel-change p90 {float(np.nanpercentile(own.velocity_change_ratio, 90)):.2f})")
    print(f"  bar: seam step ≤ 1.1× on every cyclic corpus clip: {'PASS' if loop_ok else 'FAIL'}")

    print("\nskipped runs:")
    for m, items in skipped.items():
        uniq = sorted(set(i.split(": ", 1)[1] for i in items))
        print(f"  {m}: {len(items)} run(s): {'; '.join(u[:90] for u in uniq[:3])}")
    if not skipped:
        print("  none")
    print("\nseconds per method (all runs): "
          + ", ".join(f"{m} {s:.1f}" for m, s in seconds.items()))
    print(f"total {time.perf_counter() - start:.0f} s")
    failed = [f"{m}:{f}" for m, v in verdicts.items() for f, r in v.items() if r == "FAIL"]
    print("summary (all clips): " + ("every bar PASS" if not failed else "FAIL " + ", ".join(failed)))
    failed = [f"{m}:{f}" for m, v in detected.items() for f, r in v.items() if r == "FAIL"]
    print("summary (corpus clips detect_cycles calls cyclic): "
          + ("every bar PASS" if not failed else "FAIL " + ", ".join(failed)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
