"""Long captures: does ``retime(method="auto")`` keep their cycle, and at what cost?

Cycle detection reads a long clip at a lower rate (``motioncore.retime._detection_step``).
For three steady clips at 10 000, 40 000 and 150 000 frames it prints, for our
code beside a baseline from the same run:

- the path ``auto`` took, the whole-clip period and confidence it read;
- the cadence: the YIN period (``motioncore.quality.yin_period``, a centred
  2048-frame window of the row that moves most) of the output over the
  input's, minus 1 (0: each step lasts as long as in the input; +0.5 at ×1.5:
  the clip was slowed down, reparam or resample);
- the swing kept: the smallest range of that row over a one-cycle window of
  the output (the cycle ``detect_cycles`` reads at full rate) over the input's
  median one (1: every cycle keeps its swing; cycles overlap-added out of
  phase dip below);
- the CPU time of the detection alone (``_detect`` on the continuous signals)
  and of the whole retime (×1.5, open, the report measured).

The clips: ``walker``, a two-joint walker (Hips travelling, one thigh; stride
123.4 frames at 120 fps, ``tests/motioncore/synthetic.walker``); ``sine``, two
joints at 100 fps with a 62.83-frame period; ``cmu-loop``, the CMU walk's
seamless 444-frame loop (``retime(duration_s=3.7, loop=True)``, 3 strides of
148) tiled with its root travel continued (skipped without ``../shared/corpus``).
A last line per clip gives ``detect_cycles`` at full rate (what ``/v1/cycles``
reads) for reference.

The baseline is the length-only rule this replaced (the step doubles while the
clip keeps 2048 samples, whatever its frame rate), patched into this process;
``--code DIR`` takes another checkout's ``motioncore`` instead (e.g.
``git archive main motioncore | tar -x -C DIR``; it reads each clip through BVH
text, 6 decimals). Times are this process's CPU
time (``time.process_time``).

Run:  .venv/bin/python bench/long_detection.py  [--frames 10000 40000 150000] [--code DIR]
                                               [--clips walker sine cmu-loop]
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path
from types import ModuleType
from typing import Callable

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script: the helpers live in tests/ and bench/
    sys.path.insert(0, str(ROOT))

import motioncore  # noqa: E402
from bench.retime_speed import load_checkout  # noqa: E402
from motioncore import quality  # noqa: E402
from tests.motioncore.synthetic import two_joint_sine, walker  # noqa: E402

CORPUS = ROOT.parent / "shared" / "corpus"
FACTOR = 1.5


def _sine(n_frames: int) -> motioncore.Motion:
    """Two joints (Hips travelling 10 units/s, a thigh), a 20π-frame sine at 100 fps."""
    data = two_joint_sine(n_frames, hips_height=45.0)
    rig = walker(2, 123.4, legs=1)  # its two-joint skeleton and channel names
    return motioncore.Motion(data=data, channels=rig.channels, frame_time=0.01, skeleton=rig.skeleton)


def _cmu_loop() -> Callable[[int], motioncore.Motion] | None:
    path = CORPUS / "cmu_12_01_walk.bvh"
    if not path.is_file():
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        loop = motioncore.retime(motioncore.read_bvh(path), duration_s=3.7, loop=True).motion
    d, names = loop.data, list(loop.channels)

    def tiled(n_frames: int) -> motioncore.Motion:
        k = n_frames // d.shape[1] + 1
        out = np.tile(d, (1, k))[:, :n_frames]
        for r in (names.index("Hips.Xposition"), names.index("Hips.Zposition")):
            per_loop = d[r, -1] - d[r, 0] + (d[r, 1] - d[r, 0])
            out[r] = (d[r][None, :] + per_loop * np.arange(k)[:, None]).ravel()[:n_frames]
        return motioncore.Motion(data=out, channels=loop.channels, frame_time=loop.frame_time,
                                 skeleton=loop.skeleton)
    return tiled


def _length_only_step(n_frames: int, *_: float) -> int:
    """The rule this replaced: the step from the clip's length alone."""
    step = 1
    while n_frames // (2 * step) >= 1024:
        step *= 2
    return step


def _moving_row(x: np.ndarray) -> int:
    return int(np.argmax(np.ptp(np.diff(x, axis=1), axis=1)))


def _swing_kept(x: np.ndarray, y: np.ndarray, period_frames: float) -> float:
    """The smallest range of the moving row over any one-cycle window of the
    output, over the input's median one (1: every cycle keeps its swing; cycles
    blended out of phase dip below)."""
    row, w = _moving_row(x), max(2, int(round(period_frames)))

    def ranges(a: np.ndarray) -> np.ndarray:
        k = a.size // w
        return np.ptp(a[: k * w].reshape(k, w), axis=1)
    return float(ranges(y[row]).min() / np.median(ranges(x[row])))


def _cadence(x: np.ndarray, y: np.ndarray) -> float:
    row = _moving_row(x)

    def yin(a: np.ndarray) -> float:
        start = (a.size - 2048) // 2
        return float(quality.yin_period(a[start : start + 2048], max_period=1024).period_frames[0])
    return yin(y[row]) / yin(x[row]) - 1.0


def _run(pkg: ModuleType, m: motioncore.Motion, period_frames: float) -> str:
    if pkg is not motioncore:  # another checkout's Motion class: its own parse of the clip
        m = pkg.parse_bvh(motioncore.format_bvh(m))
    mod = sys.modules[pkg.__name__ + ".retime"]
    raw, fps, names, _ = mod._coerce(m, None, None)
    sig = mod._continuous_signals(raw, names, fps)
    t0 = time.process_time()
    mod._detect(sig.x, fps, names, None)
    t_detect = time.process_time() - t0
    t0 = time.process_time()
    res = pkg.retime(m, factor=FACTOR)
    t_retime = time.process_time() - t0
    rep = res.report
    return (f"{rep.path:<12} period {rep.period_frames:9.2f} conf {rep.cycle_confidence:4.2f} "
            f"cadence {_cadence(m.data, res.data):+7.3f} swing {_swing_kept(m.data, res.data, period_frames):4.2f}"
            f"  detect {t_detect:6.2f} s  "
            f"retime {t_retime:6.2f} s")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--frames", type=int, nargs="+", default=[10_000, 40_000, 150_000])
    parser.add_argument("--clips", nargs="+", default=["walker", "sine", "cmu-loop"])
    parser.add_argument("--code", type=Path, help="the baseline: this checkout's motioncore")
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore")
    ours_mod = sys.modules["motioncore.retime"]
    if args.code:
        baseline, base_label = load_checkout(args.code.resolve()), f"{args.code}"
    else:
        baseline, base_label = motioncore, "length-only step"
    makers: dict[str, Callable[[int], motioncore.Motion] | None] = {
        "walker": lambda n: walker(n, 123.4, legs=1), "sine": _sine, "cmu-loop": _cmu_loop()}
    ours_step = ours_mod._detection_step
    print(f"retime x{FACTOR}, auto; baseline: {base_label}")
    for name in args.clips:
        make = makers[name]
        if make is None:
            print(f"{name}: skipped (no {CORPUS})")
            continue
        for n in args.frames:
            m = make(n)
            fps = m.fps
            print(f"{name} {n} frames, {fps:g} fps  (step: ours {ours_step(n, fps)}, "
                  f"length-only {_length_only_step(n)})")
            t0 = time.process_time()
            full = motioncore.detect_cycles(m, track=False, per_channel=False)
            t_full = time.process_time() - t0
            period = float(full.period_frames)
            print(f"  ours      {_run(motioncore, m, period)}")
            if args.code:
                print(f"  baseline  {_run(baseline, m, period)}")
            else:
                ours_mod._detection_step = _length_only_step
                try:
                    print(f"  baseline  {_run(motioncore, m, period)}")
                finally:
                    ours_mod._detection_step = ours_step
            print(f"  full rate detect_cycles: period {period:.2f} conf {full.confidence:.2f}, "
                  f"{t_full:.2f} s")
            sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
