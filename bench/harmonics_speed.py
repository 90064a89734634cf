"""How long the harmonic decomposition takes, beside the LCT retime of the same array.

    .venv/bin/python bench/harmonics_speed.py [--channels 96] [--frames 7200] [--repeats 5]

The signal is a synthetic skeleton: ``channels`` paths at 120 fps sharing one
gait whose pace drifts (±8 %), each with its own harmonic amplitudes and phase
offsets, a slow drift on some channels and a little texture (seeded, so every
run times the same array). Every measurement is repeated ``repeats`` times,
interleaved with the baselines so that load on a shared machine hits all of
them alike; the medians and their ratios are printed.

Baselines, measured in the same run:
- ``motioncore.retime(data, fps=120, factor=2, method="lct")`` — the LCT
  retime of the same array (the goal: decomposition ≤ 10× this);
- one ``scipy.fft.dct`` type-4 forward + inverse over the array — the floor
  of any transform-based method.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from scipy import fft as sp_fft

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import motioncore  # noqa: E402
from motioncore import decompose_harmonics, retime_harmonic  # noqa: E402

FPS = 120.0


def synthetic_skeleton(n_channels: int, n_frames: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(n_frames) / FPS
    pace = 1.0 + 0.08 * np.sin(2 * np.pi * t / (n_frames / FPS))  # Hz
    phi = 2 * np.pi * np.cumsum(pace) / FPS
    data = np.empty((n_channels, n_frames))
    for c in range(n_channels):
        amps = rng.uniform(0.0, 20.0, 4) * np.array([1.0, 0.6, 0.3, 0.15])
        offs = rng.uniform(-np.pi, np.pi, 4)
        x = sum(a * np.cos((k + 1) * phi + o) for k, (a, o) in enumerate(zip(amps, offs)))
        x += rng.uniform(-1, 1) * 5.0 * t if c % 3 == 0 else 0.0
        x += 0.3 * rng.standard_normal(n_frames)
        data[c] = x
    return data


def timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--channels", type=int, default=96)
    ap.add_argument("--frames", type=int, default=7200)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--each", action="store_true", help="also time groups='each' (one fundamental per channel)")
    args = ap.parse_args()

    data = synthetic_skeleton(args.channels, args.frames)
    has_retime = hasattr(motioncore, "retime")

    # The figure of merit: the default decomposition interleaved with its
    # baselines, repeat by repeat. The extra cases run afterwards (so their
    # large arrays do not disturb the caches between the timed pairs).
    cases: dict[str, callable] = {
        "dct4 forward+inverse (floor)": lambda: sp_fft.idct(
            sp_fft.dct(data, type=4, norm="ortho", axis=-1), type=4, norm="ortho", axis=-1
        ),
    }
    if has_retime:
        cases["retime lct, factor 2 (baseline)"] = lambda: motioncore.retime(data, fps=FPS, factor=2, method="lct")
    cases["decompose_harmonics stft (default)"] = lambda: decompose_harmonics(data, fps=FPS)
    extras: dict[str, callable] = {
        "decompose_harmonics gabor": lambda: decompose_harmonics(data, fps=FPS, method="gabor"),
        "retime_harmonic, factor 2": lambda: retime_harmonic(data, fps=FPS, n_frames_out=2 * args.frames),
    }
    if args.each:
        extras["decompose_harmonics stft, groups='each'"] = lambda: decompose_harmonics(data, fps=FPS, groups="each")

    # warm-up (imports, FFT plans)
    for fn in cases.values():
        fn()
    times: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(args.repeats):
        for name, fn in cases.items():
            times[name].append(timed(fn))
    for name, fn in extras.items():
        fn()
        times[name] = [timed(fn) for _ in range(max(1, args.repeats // 2))]
    cases.update(extras)

    med = {name: statistics.median(v) for name, v in times.items()}
    base_name = "retime lct, factor 2 (baseline)" if has_retime else "dct4 forward+inverse (floor)"
    base = med[base_name]
    floor = med["dct4 forward+inverse (floor)"]
    print(f"signal: ({args.channels}, {args.frames}) at {FPS:g} fps, {args.repeats} interleaved repeats, medians")
    print(f"{'case':44s} {'median s':>10s} {'× ' + ('lct retime' if has_retime else 'dct4'):>14s} {'× dct4':>10s}")
    for name in cases:
        print(f"{name:44s} {med[name]:10.3f} {med[name] / base:14.2f} {med[name] / floor:10.1f}")
    ratio = med["decompose_harmonics stft (default)"] / base
    goal = 10.0
    verdict = "meets" if ratio <= goal else "misses"
    print(f"decomposition / {base_name}: {ratio:.2f}× — {verdict} the goal of ≤ {goal:g}×")


if __name__ == "__main__":
    main()
