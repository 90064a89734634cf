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
- the warm small retime a game server asks for (issue 14): the corpus walk
  ``cmu_12_01_walk`` (96 × 524 at 120 fps) → 600 frames with its
  ``prepare_retime`` plan, in ms per call (median and best of many calls);
  skipped when ``../shared/corpus`` is absent;
- pytsmod WSOLA with a window of one cycle (the best audio peer);
- with ``--code DIR``: the same retimes by another checkout's ``motioncore``
  (``DIR/motioncore``, imported in this process under another package name:
  its modules import each other relatively), timed against ours in paired
  rounds (``--pairs``, default 30): each round times both once, in an order a
  seeded shuffle picks (``--seed``), and the change printed is the median of
  the rounds' ratios. A fixed order read up to ~6% in favour of whichever ran
  second for two identical trees; ``--control`` times this tree against
  itself, loaded a second time, and should read about 0%. So "before" and
  "after" come from one run, e.g.
  ``mkdir /tmp/before && git archive a6a4caa motioncore | tar -x -C /tmp/before``
  then ``--code /tmp/before``. The outputs are compared: bit-identical, or their
  largest change relative per channel, printed beside the baseline's own change
  when every input value moves one ulp (rounding alone; joints that pass near
  gimbal lock magnify it).

Times are the process's CPU time (``time.process_time``; ``--clock wall`` for the
wall clock): on a machine shared with other work the wall clock counts their
time slices too, and far more of them in a 300 ms call than in the 6 ms floor.

Goals: retime ≤ 20× the floor (issue 12, rotations included); peak memory (tracemalloc, everything allocated
during the call, output included) ≤ 4× the input array; no regression of more than 5% against the baseline
(issue 13).

Run:  .venv/bin/python bench/retime_speed.py  [--repeat 15] [--no-wsola] [--bare] [--frames N]
                                                [--code DIR | --control] [--pairs 30] [--seed 0]
                                                [--no-warm] [--clock cpu|wall]
(``--frames 600``: a short multi-cycle clip, where per-call overheads weigh more)
"""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
import time
import tracemalloc
import warnings
from pathlib import Path
from types import ModuleType
from typing import Callable

import numpy as np
import scipy.fft

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # bench/ is run as a script; the helpers live in tests/
    sys.path.insert(0, str(ROOT))

import motioncore  # noqa: E402
from motioncore import retime  # noqa: E402
from tests.motioncore.synthetic import skeleton_like  # noqa: E402

N_CHANNELS, N_FRAMES, FPS, PERIOD = 96, 7200, 120.0, 97.3
CORPUS = Path(__file__).resolve().parents[1].parent / "shared" / "corpus"
WARM_BVH, WARM_FRAMES_OUT = "cmu_12_01_walk.bvh", 600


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


# What a timing counts: the process's CPU time (default: on a shared machine the
# wall clock also counts other processes' time slices, which hit a 300 ms call
# far more often than a 6 ms one and so inflate the ratio), or the wall clock.
CLOCKS = {"cpu": time.process_time, "wall": time.perf_counter}
clock = CLOCKS["cpu"]


def best_of(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = clock()
        fn()
        best = min(best, clock() - t0)
    return best


def load_checkout(code: Path) -> ModuleType:
    """``code/motioncore`` as the package ``motioncore_baseline`` (beside ours)."""
    init = code / "motioncore" / "__init__.py"
    if not init.is_file():
        raise SystemExit(f"--code {code}: no motioncore/__init__.py there")
    spec = importlib.util.spec_from_file_location(
        "motioncore_baseline", init, submodule_search_locations=[str(init.parent)])
    module = importlib.util.module_from_spec(spec)
    sys.modules["motioncore_baseline"] = module
    spec.loader.exec_module(module)
    return module


def describe(code: Path) -> str:
    try:
        rev = subprocess.run(["git", "-C", str(code), "log", "-1", "--format=%h"],
                             capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return str(code)  # (an exported tree: name it by its folder)
    return f"{code} @ {rev}"


def relative_change(y: np.ndarray, reference: np.ndarray) -> float:
    """The largest change of a channel over that channel's largest |value| (a
    channel that stays near 0: over a millionth of the largest of all)."""
    scale = np.maximum(np.abs(reference).max(axis=1), 1e-6 * np.abs(reference).max())
    return float((np.abs(y - reference).max(axis=1) / scale).max())


def peak_bytes(fn) -> int:
    tracemalloc.start()
    fn()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak


def warm_figures(packages: dict[str, ModuleType], calls: int, rng: np.random.Generator
                 ) -> dict[str, tuple[float, float]] | None:
    """Median and best ms per warm call of each package, interleaved in rounds
    (the packages' order in each round shuffled by ``rng``)."""
    path = CORPUS / WARM_BVH
    if not path.is_file():
        return None
    setups = {}
    for label, pkg in packages.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            walk = pkg.read_bvh(path)
        plan = pkg.prepare_retime(walk)
        pkg.retime(walk, frames=WARM_FRAMES_OUT, plan=plan)
        setups[label] = (pkg, walk, plan)
    times: dict[str, list[float]] = {label: [] for label in packages}
    rounds = max(1, calls // 10)  # (short rounds: the shuffled order evens out)
    labels = list(setups)
    for r in range(rounds):
        for label in (labels[i] for i in rng.permutation(len(labels))):
            pkg, walk, plan = setups[label]
            for k in range(calls // rounds):
                # A different length every call (600, 601, 599, …), as the service bench asks.
                n_out = WARM_FRAMES_OUT + (k + 1) // 2 * (1 if k % 2 else -1)
                t0 = clock()
                pkg.retime(walk, frames=n_out, plan=plan)
                times[label].append(clock() - t0)
    return {label: (1e3 * float(np.median(v)), 1e3 * float(np.min(v))) for label, v in times.items()}


def paired_rounds(fns: dict[str, Callable[[], object]], rounds: int, rng: np.random.Generator
                  ) -> dict[str, list[float]]:
    """Each function timed once per round, in an order shuffled each round by
    ``rng`` (whichever runs second in a fixed order gains a warm cache, or
    loses to a burst of load, every round: a bias of up to ~6% between two
    identical trees). The times by label, round by round, so that round k's
    times form a pair."""
    labels = list(fns)
    times: dict[str, list[float]] = {label: [] for label in labels}
    for _ in range(rounds):
        for i in rng.permutation(len(labels)):
            t0 = clock()
            fns[labels[i]]()
            times[labels[i]].append(clock() - t0)
    return times


def paired_change(ratios: list[float]) -> tuple[float, float, float]:
    """The median of paired ratios (ours / baseline, per round) as a change, and
    its quartiles: load that hits one round hits both of its times alike."""
    low, median, high = np.percentile(ratios, [25, 50, 75])
    return float(median) - 1.0, float(low) - 1.0, float(high) - 1.0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=15)
    parser.add_argument("--no-wsola", action="store_true")
    parser.add_argument("--bare", action="store_true", help="no channel names (scalar rows)")
    parser.add_argument("--frames", type=int, default=N_FRAMES,
                        help=f"clip length (default {N_FRAMES}; 120 is the service's one-cycle clip)")
    parser.add_argument("--code", type=Path, help="also time this checkout's motioncore (the baseline)")
    parser.add_argument("--control", action="store_true",
                        help="time this tree against itself, loaded a second time (should read ~0%%)")
    parser.add_argument("--pairs", type=int, default=30,
                        help="paired rounds of ours against the baseline (default 30)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the rounds' order")
    parser.add_argument("--no-warm", action="store_true", help="skip the warm small retime")
    parser.add_argument("--warm-calls", type=int, default=300)
    parser.add_argument("--clock", choices=sorted(CLOCKS), default="cpu",
                        help="cpu: the process's CPU time (default); wall: the wall clock")
    args = parser.parse_args(argv)
    global clock
    clock = CLOCKS[args.clock]
    if args.control and args.code:
        parser.error("--control times this tree against itself: leave out --code")
    if args.control:
        args.code = ROOT
    baseline = load_checkout(args.code.resolve()) if args.code else None
    n_frames = args.frames
    x = clip(n_frames=n_frames)
    names = None if args.bare else channel_names()
    x[2] += np.arange(n_frames) * (150.0 / FPS)  # the root walks forward, 150 units/s
    retime(x, fps=FPS, factor=2.0, channels=names)  # warm-up (imports, FFT plans)
    if baseline is not None:
        base_out = baseline.retime(x, fps=FPS, factor=2.0, channels=names).data
        ours_out = retime(x, fps=FPS, factor=2.0, channels=names).data
        same = np.array_equal(base_out, ours_out)
        diff = float(np.max(np.abs(base_out - ours_out)))
        diff_rel = relative_change(ours_out, base_out)
        # What rounding alone moves: the baseline's own output when every input
        # value moves by one ulp of itself (zeros stay zeros; joints near gimbal
        # lock magnify it, and so they do ours).
        nudged = baseline.retime(x * (1.0 + np.finfo(float).eps), fps=FPS, factor=2.0,
                                 channels=names).data
        ulp_rel = relative_change(nudged, base_out)
        del base_out, ours_out, nudged

    def floor() -> None:
        scipy.fft.idct(scipy.fft.dct(x, type=4, axis=-1), type=4, axis=-1)

    retime_mod = sys.modules["motioncore.retime"]
    result = retime(x, fps=FPS, factor=2.0, channels=names)
    plan = retime_mod._plan(n_frames, 2 * n_frames, result.report.period_frames, loop=False,
                            nearest=names is not None)
    key = None if names is None else tuple(names)
    signals = getattr(retime_mod, "_continuous_signals", None)
    sig = signals(x, key, FPS) if signals is not None and key is not None else None
    # The undo runs on the output, twice the input's length: time it there.
    source = sig.x if sig is not None else x
    # (no LCT plan for a clip under about two cycles: the undo then runs on the
    # signals laid twice, and the dilation line is left out)
    y_signals = retime_mod._run_lct(source, plan) if plan is not None \
        else np.concatenate([source, source], axis=1)

    def continuous() -> None:
        if sig is not None:
            signals(x, key, FPS)

    def undo() -> None:
        if sig is not None:
            retime_mod._restore(np.array(y_signals), sig)

    # Interleave the timings so a burst of load on the machine hits all of them.
    t_floor = t_retime = t_detect = t_dilate = t_signals = t_undo = t_base = float("inf")
    ratios: list[float] = []  # ours / the baseline, one per round (paired_rounds)
    for _ in range(args.repeat):
        t_floor = min(t_floor, best_of(floor, 1))
        if baseline is None:
            t_retime = min(t_retime, best_of(lambda: retime(x, fps=FPS, factor=2.0, channels=names), 1))
        t_signals = min(t_signals, best_of(continuous, 1))
        t_undo = min(t_undo, best_of(undo, 1))
        t_detect = min(t_detect, best_of(lambda: retime_mod._detect(x, FPS, key, None), 1))
        if plan is not None:
            t_dilate = min(t_dilate, best_of(lambda: retime_mod._run_lct(source, plan), 1))
    if baseline is not None:
        ours_times, base_times = paired_rounds(
            {"ours": lambda: retime(x, fps=FPS, factor=2.0, channels=names),
             "baseline": lambda: baseline.retime(x, fps=FPS, factor=2.0, channels=names)},
            args.pairs, np.random.default_rng(args.seed)).values()
        t_retime, t_base = min(ours_times), min(base_times)
        ratios = [o / b for o, b in zip(ours_times, base_times)]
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

    peak = peak_bytes(lambda: retime(x, fps=FPS, factor=2.0, channels=names))
    base_peak = peak_bytes(lambda: baseline.retime(x, fps=FPS, factor=2.0, channels=names)) \
        if baseline is not None else 0

    rep = result.report
    print(f"retime speed — x {x.shape} float64 ({x.nbytes / 1e6:.1f} MB), factor 2, "
          f"best of {args.repeat}, {'CPU time of this process' if args.clock == 'cpu' else 'wall clock'}")
    print(f"  detected period {rep.period_frames:.3f} frames (true {PERIOD}), "
          f"block {rep.block_length}, path {getattr(rep, 'path', rep.method)}, "
          f"{'bare rows' if names is None else 'skeleton layout (rotations as rotations)'}")
    print(f"  floor: scipy.fft.dct+idct type 4     {1e3 * t_floor:8.1f} ms   1.0×")
    print(f"  motioncore.retime (all included)     {1e3 * t_retime:8.1f} ms "
          f"{t_retime / t_floor:5.1f}×   goal ≤ 20×: {'PASS' if t_retime <= 20 * t_floor else 'FAIL'}")
    if sig is not None:
        print(f"    of which continuous signals        {1e3 * t_signals:8.1f} ms "
              f"{t_signals / t_floor:5.1f}×   (rotations as log maps, the root's velocity)")
        print(f"    of which their undo (the output)   {1e3 * t_undo:8.1f} ms "
              f"{t_undo / t_floor:5.1f}×   (Euler angles, the root's path integrated)")
    else:
        t_signals = t_undo = 0.0
    print(f"    of which detect_cycles             {1e3 * t_detect:8.1f} ms {t_detect / t_floor:5.1f}×")
    if plan is not None:
        print(f"    of which overlap-add dilation      {1e3 * t_dilate:8.1f} ms {t_dilate / t_floor:5.1f}×")
    else:
        t_dilate = 0.0
    rest = t_retime - t_detect - t_dilate - t_signals - t_undo
    print(f"    rest (gait evidence, report)       {1e3 * max(rest, 0.0):8.1f} ms"
          + ("   (within the timing noise)" if rest <= 0 else ""))
    if baseline is not None:
        change, low, high = paired_change(ratios)
        print(f"  baseline retime ({'control: this tree again' if args.control else describe(args.code)})")
        print(f"                                       {1e3 * t_base:8.1f} ms {t_base / t_floor:5.1f}×   "
              f"ours {change:+.1%} against it: median of {len(ratios)} paired rounds, each timing "
              f"both in a seeded random order (seed {args.seed}); quartiles {low:+.1%} … {high:+.1%}")
        print(f"                                       goal: no regression over 5%: "
              f"{'PASS' if change <= 0.05 else 'FAIL'}; outputs "
              + ("bit-identical" if same else
                 f"differ by up to {diff:.2e}, {diff_rel:.1e} relative per channel (the baseline's own "
                 f"moves {ulp_rel:.1e} when its input moves one ulp)"))
    if np.isfinite(t_wsola):
        print(f"  pytsmod WSOLA (window one cycle)     {1e3 * t_wsola:8.1f} ms "
              f"{t_wsola / t_floor:5.1f}×")
    else:
        print("  pytsmod WSOLA: skipped (not installed or --no-wsola)")
    limit = 4 * x.nbytes
    print(f"  peak memory of retime (tracemalloc)  {peak / 1e6:8.1f} MB {peak / x.nbytes:5.2f}× input, "
          f"4× input = {limit / 1e6:.1f} MB: {'PASS' if peak <= limit else 'FAIL'}  (the output alone is 2×)")
    if baseline is not None:
        print(f"  peak memory of the baseline          {base_peak / 1e6:8.1f} MB "
              f"{base_peak / x.nbytes:5.2f}× input")
    if not args.no_warm:
        packages = {"ours": motioncore}
        if baseline is not None:
            packages["baseline"] = baseline
        warm = warm_figures(packages, args.warm_calls, np.random.default_rng(args.seed))
        if warm is None:
            print(f"  warm small retime: skipped ({CORPUS / WARM_BVH} not found)")
        else:
            print(f"  warm small retime ({WARM_BVH} 96 × 524 → {WARM_FRAMES_OUT}±n frames, "
                  f"prepare_retime plan; ms per call, median / best of {args.warm_calls})")
            for label, (med, best) in warm.items():
                extra = ""
                if label == "ours" and "baseline" in warm:
                    extra = f"   {med / warm['baseline'][0] - 1.0:+.1%} against the baseline (median)"
                print(f"    {label:9s} {med:6.2f} / {best:6.2f} ms{extra}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
