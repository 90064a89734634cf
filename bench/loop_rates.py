"""How a loop moves, per cycle, against the clip it loops (issue 12: "Loop mode
keeps the root's per-cycle travel ... That is what a game applies").

    .venv/bin/python bench/loop_rates.py                 # needs ../shared/corpus
    .venv/bin/python bench/loop_rates.py --clips circle Flat04
    .venv/bin/python bench/loop_rates.py --code DIR      # beside another checkout's motioncore
                                                         # (git archive <rev> motioncore | tar -x -C DIR)

Every loop cell of the pose bench (its 12 walk/run/jog clips, trimmed as it
trims them, × 0.5 / 2 / 3.3, ``auto``), then the README's loops (whole files,
as a user sends them): 3.7 s of the CMU walk, the circle walk and PFNN
NewCaptures10, and 5 s of PFNN Flat04.

Per loop, output over input:

- ``speed`` / ``turn``: the pelvis's mean horizontal speed and the mean
  |d heading/dt| of the hips smoothed over 1 s (``pose_quality``, as
  ``../shared/yardstick/posemetrics.py`` reads them; turn — where the input
  turns under 5°/s or the loop is under 1 s);
- ``fwd`` / ``yaw``: the report's ``root_motion`` (the root's heading-frame
  forward speed and turning rate per second, what a game applies) over the
  input's mean of the same rows, read the way ``_clip_mean_rates`` reads them
  for a repeated cycle;
- ``turn°/cyc``: the report's ``per_cycle.turn_deg`` beside the input's mean
  turning over one loop cycle (``loop_period_frames``);
- ``nov med`` / ``nov p99``, ``seam``, ``slide``: the pose bench's novelty,
  loop step ratio and foot slide ratio of the same loop (its bars: 0.5 / 1.5,
  1.1, 2; whole files are measured against the whole input, its reset jump
  included, so their seam reads low);
- ``pace``: the loop's cadence, input cycle over loop cycle (a loop of K whole
  cycles plays its steps this much quicker; its per-second rates scale with it).

The baseline is the input itself, in the same run; ``--code DIR`` adds the
same figures from another checkout's ``motioncore``.
"""

from __future__ import annotations

import argparse
import importlib
import math
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
CORPUS = ROOT.parent / "shared" / "corpus"

LOOP_FACTORS = (0.5, 2.0, 3.3)
README_LOOPS = (("cmu_12_01_walk", 3.7), ("mixamo_walk_in_circle_60fps", 3.7),
                ("pfnn_NewCaptures10_000_walk", 3.7), ("pfnn_LocomotionFlat04_000_jog", 5.0))


def _tree() -> Path:
    """The tree whose motioncore runs: --tree DIR (a --code child), else ours."""
    if "--tree" in sys.argv:
        return Path(sys.argv[sys.argv.index("--tree") + 1]).resolve()
    return ROOT


sys.path.insert(0, str(_tree()))
from motioncore import bvh, pose_quality as pq, pose_signals as ps  # noqa: E402

rt = importlib.import_module("motioncore.retime")


def input_rates(ps, motion, period: int) -> tuple[float, float]:
    """The input's mean root forward speed (units/s) and turning (deg/s), over
    every whole ``period``-frame window when it holds two, else over all frames."""
    x, pose = ps.to_pose_signals(np.asarray(motion.data, dtype=np.float64), motion.channels,
                                 fps=motion.fps)
    root = pose.root
    rows = [x[root.pos_rows[2]] if root.pos_rows[2] >= 0 else np.zeros(x.shape[1]),
            x[root.rot_row("Y")] if root.rot is not None else np.zeros(x.shape[1])]
    v = np.array(rows)
    n = v.shape[1]
    if 1 <= period and n >= 2 * period - 1:
        cum = np.concatenate([np.zeros((2, 1)), np.cumsum(v, axis=1)], axis=1)
        means = (cum[:, period:] - cum[:, : n - period + 1]).mean(axis=1) / period
    else:
        means = v.mean(axis=1)
    return float(means[0]), float(means[1])


def cell(motion, *, factor: float | None = None, duration_s: float | None = None) -> dict:
    kw = dict(factor=factor) if factor is not None else dict(duration_s=duration_s)
    res = rt.retime(motion, loop=True, **kw)
    rep = res.report
    x, y = pq.pose_clip(motion), pq.pose_clip(motion, res.data)
    sx, sy = pq.pelvis_speed(x), pq.pelvis_speed(y)
    tx, ty = pq.turn_rate(x), pq.turn_rate(y)
    fig = pq.pose_figures(x, y, res.data.shape[1] / motion.n_frames, loop=True)
    nov = np.asarray(fig["novelty_rel"])
    period = rep.period_frames or float("nan")
    lp = rep.loop_period_frames or period
    fwd_in, yaw_in = input_rates(ps, motion, int(round(period)) if math.isfinite(period) else 0)
    rm = rep.root_motion or {}
    fwd_out = rm.get("forward_speed_per_s", float("nan"))
    yaw_out = rm.get("turn_rate_deg_per_s") or float("nan")
    per = (rm.get("per_cycle") or {}).get("turn_deg")
    return dict(
        n_out=res.data.shape[1], path=rep.path, loop_period=lp, pace=period / lp,
        speed=sy / sx if sx > 1e-6 else float("nan"),
        turn=ty / tx if tx > 5.0 and math.isfinite(ty) else float("nan"),
        fwd=fwd_out / fwd_in if abs(fwd_in) > 1e-9 else float("nan"),
        yaw=yaw_out / yaw_in if abs(yaw_in) > 1e-3 else float("nan"),
        turn_cyc=float("nan") if per is None else per, turn_cyc_in=yaw_in * lp / motion.fps,
        yaw_in=yaw_in, reason=rep.reason, nov_med=float(np.median(nov)),
        nov_p99=float(np.percentile(nov, 99)), seam=float(fig["seam_ratio"]),
        slide=float(fig["foot_slide_ratio"]))


def _f(v: float, w: int = 7, d: int = 3) -> str:
    return f"{'—':>{w}s}" if v is None or not math.isfinite(v) else f"{v:{w}.{d}f}"


def row(label: str, c: dict) -> str:
    return (f"  {label:44s} {c['path']:12s} {c['n_out']:5d} {c['loop_period']:7.1f} {_f(c['pace'])} "
            f"{_f(c['speed'])} {_f(c['turn'])} {_f(c['fwd'])} {_f(c['yaw'])} "
            f"{_f(c['turn_cyc'], 9, 1)} {_f(c['turn_cyc_in'], 9, 1)} "
            f"{_f(c['nov_med'])} {_f(c['nov_p99'])} {_f(c['seam'])} {_f(c['slide'])}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--corpus", type=Path, default=CORPUS)
    ap.add_argument("--clips", nargs="*", default=(), help="only clips whose name holds one of these")
    ap.add_argument("--code", type=Path, default=None, help="another checkout's tree, as a baseline")
    ap.add_argument("--tree", type=Path, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--no-readme", action="store_true", help="the pose bench's cells only")
    ap.add_argument("--reasons", action="store_true", help="print each loop's report.reason")
    args = ap.parse_args()
    if not (args.corpus / "MANIFEST.tsv").is_file():
        print(f"corpus not found at {args.corpus}; nothing to measure")
        return
    warnings.simplefilter("ignore")
    from retime_quality_pose import _trimmed, locomotion_names

    from motioncore.bvh import read_bvh

    # Trimmed as the pose bench trims, by our tree, before any tree is swapped in.
    trimmed = {n: _trimmed(read_bvh(args.corpus / f"{n}.bvh"))[0].data
               for n in locomotion_names(args.corpus) if not args.clips or any(c in n for c in args.clips)}
    names = [n for n in locomotion_names(args.corpus)
             if not args.clips or any(c in n for c in args.clips)]
    cells: list[tuple[str, str, dict]] = []
    for name in names:
        for f in LOOP_FACTORS:
            cells.append((f"{name} ×{f:g}", name, dict(factor=f, trim=True)))
    if not args.no_readme:
        for name, d in README_LOOPS:
            if not args.clips or any(c in name for c in args.clips):
                cells.append((f"{name} {d:g} s (whole file)", name, dict(duration_s=d, trim=False)))
    print(f"loop rates of {_tree()} (output over input): yardstick speed / turn; report root_motion "
          "forward / yaw per second over the input's mean; per-cycle turn (deg) beside the input's "
          "over one loop cycle; the pose bench's novelty, loop step and foot slide")
    print(f"  {'loop':44s} {'path':12s} {'n_out':>5s} {'cycle':>7s} {'pace':>7s} {'speed':>7s} "
          f"{'turn':>7s} {'fwd':>7s} {'yaw':>7s} {'turn°/cyc':>9s} {'input':>9s} {'nov med':>7s} "
          f"{'nov p99':>7s} {'seam':>7s} {'slide':>7s}")
    worst: dict[str, float] = {}
    for label, name, how in cells:
        motion = bvh.read_bvh(args.corpus / f"{name}.bvh")
        if how["trim"]:
            motion = motion.with_data(trimmed[name])
        c = cell(motion, **{k: v for k, v in how.items() if k != "trim"})
        print(row(label, c), flush=True)
        if args.reasons:
            print(f"      {c['reason']}")
        for k in ("speed", "turn"):
            if math.isfinite(c[k]):
                worst[k] = max(worst.get(k, 0.0), abs(c[k] - 1.0))
    print("  worst |ratio − 1|: " + ", ".join(f"{k} {v:.3f}" for k, v in worst.items()))
    if args.code is not None:  # the baseline: the same cells by another tree's motioncore
        print(flush=True)
        child = [sys.executable, __file__, "--tree", str(args.code), "--corpus", str(args.corpus)]
        child += (["--clips", *args.clips] if args.clips else []) + (["--no-readme"] if args.no_readme else [])
        subprocess.run(child, check=False)


if __name__ == "__main__":
    main()
