"""Retiming speed and memory: retime a (96, 7200) float64 clip at factor 2.

Printed side by side from the same run (ratios hold on a noisy machine,
absolute times do not):

- the floor: one forward + inverse ``scipy.fft.dct`` type 4 over the same array;
- ``motioncore.retime(x, fps=120, factor=2, channels=names)``: a skeleton's
  layout (a root with 6 channels, 30 joints × 3 rotations), so the rotations
  are retimed as rotations and the root as heading and velocity
  (:mod:`motioncore.pose_signals`); cycle detection, the dilation and the
  quality report included (what every API call pays); and its parts: the
  continuous signals and their undo, ``detect_cycles`` as retime calls it, the
  open LCT dilation alone (overlap-add: its time-domain form, no transform);
  ``--bare`` times the same array without channel names (scalar rows);
- pytsmod WSOLA with a window of one cycle (the best audio peer).

Goals: retime ≤ 20× the floor (issue 12, rotations included); peak memory (tracemalloc, everything allocated
during the call, output included) ≤ 4× the input array.

Run:  .venv/bin/python bench/retime_speed.py  [--repeat 15] [--no-wsola] [--bare] [--frames N]
(``--frames 600``: a short multi-cycle clip, where per-call overheads weigh more)
"""

from __future__ import annotations

import argparse
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import scipy.fft

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # bench/ is run as a script; the helpers live in tests/
    sys.path.insert(0, str(ROOT))

from motioncore import retime  # noqa: E402
from tests.motioncore.synthetic import skeleton_like  # noqa: E402

N_CHANNELS, N_FRAMES, FPS, PERIOD = 96, 7200, 120.0, 97.3


def clip(seed: int = 0, n_frames: int = N_FRAMES) -> np.ndarray:
    """Mocap-like: three harmonics of one 97.3-frame cycle per channel, random
    phases and amplitudes, 5% noise (the skeleton shares one cycle)."""
    return skeleton_like(N_CHANNELS, n_frames, PERIOD, seed=seed, offset=90.0)


def channel_names() -> list[str]:
    """A BVH skeleton's layout for the 96 rows: Hips with 6 channels, J1 … J30 with 3."""
    names = [f"Hips.{c}" for c in ("Xposition", "Yposition", "Zposition",
                                   "Zrotation", "Xrotation", "Yrotation")]
    names += [f"J{j}.{a}rotation" for j in range(1, 31) for a in "ZXY"]
    assert len(names) == N_CHANNELS
    return names


def best_of(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=15)
    parser.add_argument("--no-wsola", action="store_true")
    parser.add_argument("--bare", action="store_true", help="no channel names (scalar rows)")
    parser.add_argument("--frames", type=int, default=N_FRAMES,
                        help=f"clip length (default {N_FRAMES}; 120 is the service's one-cycle clip)")
    args = parser.parse_args(argv)
    n_frames = args.frames
    x = clip(n_frames=n_frames)
    names = None if args.bare else channel_names()
    x[2] += np.arange(n_frames) * (150.0 / FPS)  # the root walks forward, 150 units/s
    retime(x, fps=FPS, factor=2.0, channels=names)  # warm-up (imports, FFT plans)

    def floor() -> None:
        scipy.fft.idct(scipy.fft.dct(x, type=4, axis=-1), type=4, axis=-1)

    retime_mod = sys.modules["motioncore.retime"]
    result = retime(x, fps=FPS, factor=2.0, channels=names)
    plan = retime_mod._plan(n_frames, 2 * n_frames, result.report.period_frames, loop=False)
    key = None if names is None else tuple(names)
    signals = getattr(retime_mod, "_continuous_signals", None)

    def continuous() -> None:
        if signals is not None and key is not None:
            sig = signals(x, key, FPS)
            retime_mod._restore(np.array(sig.x), sig)

    # Interleave the timings so a burst of load on the machine hits all of them.
    t_floor = t_retime = t_detect = t_dilate = t_signals = float("inf")
    for _ in range(args.repeat):
        t_floor = min(t_floor, best_of(floor, 1))
        t_retime = min(t_retime, best_of(lambda: retime(x, fps=FPS, factor=2.0, channels=names), 1))
        t_signals = min(t_signals, best_of(continuous, 1))
        t_detect = min(t_detect, best_of(lambda: retime_mod._detect(x, FPS, key, None), 1))
        t_dilate = min(t_dilate, best_of(lambda: retime_mod._run_lct(x, plan), 1))
    t_wsola = float("nan")
    if not args.no_wsola:
        try:
            import pytsmod

            win = 2 * int(round(PERIOD / 2))
            t_wsola = best_of(lambda: pytsmod.wsola(x - x.mean(axis=1, keepdims=True), 2.0,
                                                    win_size=win, syn_hop_size=win // 2,
                                                    tolerance=win // 2), 1)
        except ImportError:
            pass

    tracemalloc.start()
    retime(x, fps=FPS, factor=2.0, channels=names)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()

    rep = result.report
    print(f"retime speed — x {x.shape} float64 ({x.nbytes / 1e6:.1f} MB), factor 2, "
          f"best of {args.repeat}")
    print(f"  detected period {rep.period_frames:.3f} frames (true {PERIOD}), "
          f"block {rep.block_length}, path {getattr(rep, 'path', rep.method)}, "
          f"{'bare rows' if names is None else 'skeleton layout (rotations as rotations)'}")
    print(f"  floor: scipy.fft.dct+idct type 4     {1e3 * t_floor:8.1f} ms   1.0×")
    print(f"  motioncore.retime (all included)     {1e3 * t_retime:8.1f} ms "
          f"{t_retime / t_floor:5.1f}×   goal ≤ 20×: {'PASS' if t_retime <= 20 * t_floor else 'FAIL'}")
    if names is not None and signals is not None:
        print(f"    of which continuous signals + undo {1e3 * t_signals:8.1f} ms "
              f"{t_signals / t_floor:5.1f}×")
    else:
        t_signals = 0.0
    print(f"    of which detect_cycles             {1e3 * t_detect:8.1f} ms {t_detect / t_floor:5.1f}×")
    print(f"    of which overlap-add dilation      {1e3 * t_dilate:8.1f} ms {t_dilate / t_floor:5.1f}×")
    rest = t_retime - t_detect - t_dilate - t_signals
    print(f"    rest (report, checks)              {1e3 * max(rest, 0.0):8.1f} ms"
          + ("   (within the timing noise)" if rest <= 0 else ""))
    if np.isfinite(t_wsola):
        print(f"  pytsmod WSOLA (window one cycle)     {1e3 * t_wsola:8.1f} ms "
              f"{t_wsola / t_floor:5.1f}×")
    else:
        print("  pytsmod WSOLA: skipped (not installed or --no-wsola)")
    ratio = peak / x.nbytes
    print(f"  peak memory of retime (tracemalloc)  {peak / 1e6:8.1f} MB {ratio:5.2f}× input   "
          f"goal ≤ 4×: {'PASS' if ratio <= 4 else 'FAIL'}  (the output alone is 2×)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
