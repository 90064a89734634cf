"""The jumps at a capture's ends, through a retime of the WHOLE file (issue 12, D2).

``bench/retime_quality_pose.py`` drops a CMU cgspeed bind-pose frame and the PFNN
jog's held tail before it retimes (``_trimmed``), so the clip-ends path
(``motioncore.clip_ends``) never runs there. A user sends the whole file. Here
every corpus clip with end segments (``find_clip_ends``: CMU 01_01 hops, 08_01
cgspeed, 12_01 walk, a bind pose frame 0 each; PFNN Flat04 jog, a held tail
after its reset), plus ``--also`` clips without (PFNN Flat09, NewCaptures10 by
default: the same figures, no ends to touch), is retimed whole, by ``auto``,
``lct`` and ``harmonic``, at factors 0.5, 0.7, 1.3, 2, 2.5, 3.3 and at
``duration_s`` 9.5 and 30, open and loop, and the same cell is retimed on the
trimmed clip (the motion between the ends) for comparison.

Printed per cell, posed by FK in the root's heading frame as
``../shared/yardstick/posemetrics.py`` reads it (the 24 joint coordinates that
move most in the input):

- ``jump`` / ``accel``: p90 over those coordinates of the output's largest
  step (second difference) over the input's (the yardstick's jump/accel ratio
  p90; the whole file's input includes its own jump, as the yardstick's does);
- ``largest``: the output's largest RMS pose step over the input's, and the
  output frame it is at (``@ k``: the step k → k + 1);
- ``tail join`` / ``head join``: the step into the held tail (out of the bind
  pose) over the input's own, RMS over the points, then the largest ratio over
  the coordinates (each coordinate's join step over that coordinate's largest
  input step); 1 = the input's jump.

``--code DIR`` runs the same cells with ``DIR``'s ``motioncore`` (e.g. ``git
archive main | tar -x -C /tmp/base-ends13``) and prints its figures in the row
beneath (``base``). ``--yardstick N`` writes the first N whole-file cells of
each clip as BVH (``motioncore.write_bvh``), runs the yardstick on them and
prints its jump/accel p90 beside ours.

Skips (exit 0, says so) when ``../shared/corpus`` is absent. About 4 minutes
for this tree on Flat04 and CMU 12_01; ``--quick``: factors 0.5, 2, 3.3 open.

Run:  .venv/bin/python bench/clip_ends_jump.py [--quick | --open] [--code DIR] [--yardstick 3]
      [--clips NAME …] [--methods M …]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path
from types import ModuleType

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT.parent / "shared" / "corpus"
YARDSTICK = ROOT.parent / "shared" / "yardstick" / "posemetrics.py"
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))
from motioncore import read_bvh, write_bvh  # noqa: E402
from motioncore.clip_ends import find_clip_ends  # noqa: E402
from motioncore.pose_quality import pose_clip  # noqa: E402
from motioncore.pose_signals import to_pose_signals  # noqa: E402
from retime_digest import load_core  # noqa: E402

CLIPS = ("pfnn_LocomotionFlat04_000_jog", "cmu_12_01_walk", "cmu_08_01_walk_cgspeed_dme", "cmu_01_01_hops")
ALSO = ("pfnn_LocomotionFlat09_000_jog_run_walk", "pfnn_NewCaptures10_000_walk")
METHODS = ("auto", "lct", "harmonic")
LENGTHS = tuple({"factor": f} for f in (0.5, 0.7, 1.3, 2.0, 2.5, 3.3)) + ({"duration_s": 9.5}, {"duration_s": 30.0})
QUICK = tuple({"factor": f} for f in (0.5, 2.0, 3.3))
N_COORDINATES = 24  # the yardstick's: the joint coordinates that move most in the input


def _coordinates(local: np.ndarray) -> np.ndarray:
    """[shape=(n_frames, n_points * 3)] heading-frame positions, flattened."""
    return local.reshape(local.shape[0], -1)


def figures(motion, out: np.ndarray, ends_out, ends_in) -> dict[str, object]:
    """The cell's figures (module docstring). ``ends_in`` / ``ends_out``: the
    input's end segments and where the retime put them (None: none, or a loop)."""
    x, y = pose_clip(motion), pose_clip(motion, out)
    cx, cy = _coordinates(x.local), _coordinates(y.local)
    keep = np.argsort(-cx.std(axis=0))[:N_COORDINATES]
    dx, dy = np.abs(np.diff(cx[:, keep], axis=0)), np.abs(np.diff(cy[:, keep], axis=0))
    ax, ay = np.abs(np.diff(cx[:, keep], 2, axis=0)), np.abs(np.diff(cy[:, keep], 2, axis=0))
    fig: dict[str, object] = {
        "jump": float(np.percentile(dy.max(0) / np.maximum(dx.max(0), 1e-12), 90)),
        "accel": float(np.percentile(ay.max(0) / np.maximum(ax.max(0), 1e-12), 90)),
        "largest": float(y.steps.max() / x.steps.max()), "at": int(y.steps.argmax()),
        "tail": None, "head": None}
    if ends_out is None or ends_in is None:
        return fig
    largest_in = dx.max(0)
    for key, k_in, k_out, present in (("tail", ends_in.stop - 1, ends_out.stop - 1, ends_in.tail),
                                      ("head", ends_in.first - 1, ends_out.first - 1, ends_in.head)):
        if present is None:
            continue
        rms = y.steps[k_out] / max(x.steps[k_in], 1e-12)
        step = np.abs(cy[k_out + 1, keep] - cy[k_out, keep])
        fig[key] = (float(rms), float((step / np.maximum(largest_in, 1e-12)).max()))
    return fig


def _ends(motion):
    x, pose = to_pose_signals(motion.data, motion.channels, fps=motion.fps)
    return find_clip_ends(x, pose)


def cell(core: ModuleType, motion, method: str, length: dict, loop: bool, ends_in):
    """The figures of one retime by ``core`` (None: refused, with why)."""
    try:
        res = core.retime(core.Motion(data=motion.data, channels=motion.channels,
                                      frame_time=motion.frame_time, skeleton=motion.skeleton)
                          if core.__name__ != "motioncore" else motion,
                          method=method, loop=loop, **length)
    except Exception as exc:  # a ParameterError (a 422): the cell is not run
        return None, f"{type(exc).__name__}: {str(exc)[:80]}"
    ends_out = None if loop or not hasattr(res, "ends") or not hasattr(res.ends, "stop") else res.ends
    return figures(motion, np.asarray(res.data), ends_out, None if loop else ends_in), res


def _join(v) -> str:
    return "—" if v is None else f"{v[0]:.2f}/{v[1]:.2f}"


def row(label: str, fig) -> str:
    if fig is None:
        return f"  {label:<10} (not run)"
    return (f"  {label:<10} jump {fig['jump']:5.2f}  accel {fig['accel']:5.2f}  largest {fig['largest']:5.2f} "
            f"@{fig['at']:<6d} tail join {_join(fig['tail']):>11}  head join {_join(fig['head']):>11}")


def yardstick(src: Path, motion, res, loop: bool) -> tuple[float, float] | None:
    """The yardstick's jump/accel p90 on ``res`` written as BVH."""
    if not YARDSTICK.is_file():
        return None
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "out.bvh"
        write_bvh(motion.with_data(np.asarray(res.data)), path)
        cmd = [sys.executable, str(YARDSTICK), str(src), str(path)] + (["--loop"] if loop else [])
        out = json.loads(subprocess.run(cmd, capture_output=True, text=True, check=True,
                                        cwd=YARDSTICK.parent).stdout)
    return out["jump_ratio"]["p90"], out["accel_ratio"]["p90"]


def _keep_worst(worst: dict, label: str, fig: dict, loop: bool, where: str) -> None:
    loop_words = " loop" if loop else ""
    figs = {f"{label} jump p90{loop_words}": fig["jump"], f"{label} accel p90{loop_words}": fig["accel"]}
    for end in ("tail", "head"):
        if fig[end] is not None:
            figs[f"{label} {end} join, coordinate"] = fig[end][1]
            figs[f"{label} {end} join, RMS"] = fig[end][0]
    for key, value in figs.items():
        if value >= worst.get(key, (-1.0, ""))[0]:
            worst[key] = (value, where)


def _name(length: dict) -> str:
    return f"×{length['factor']}" if "factor" in length else f"{length['duration_s']} s"


def run_clip(name: str, cores: list[tuple[str, ModuleType]], methods, lengths, loops, n_yard: int,
             worst: dict) -> None:
    src = CORPUS / f"{name}.bvh"
    motion = read_bvh(src)
    ends = _ends(motion)
    trimmed = motion if ends is None else motion.with_data(motion.data[:, ends.first:ends.stop])
    print(f"\n== {name}: {motion.n_frames} frames at {motion.fps:.0f} fps; ends: "
          + ("none" if ends is None else "; ".join(ends.segments())))
    done = 0
    for loop in loops:
        for length in lengths:
            for method in methods:
                print(f" {method} {_name(length)}{' loop' if loop else ''}")
                for label, core in cores:
                    fig, res = cell(core, motion, method, length, loop, ends)
                    print(row(label, fig) if fig is not None else f"  {label:<10} {res}")
                    if fig is not None:
                        _keep_worst(worst, label, fig, loop, f"{name} {method} {_name(length)}")
                    if label == "this tree" and fig is not None and done < n_yard:
                        ys = yardstick(src, motion, res, loop)
                        if ys is not None:
                            print(f"  {'yardstick':<10} jump {ys[0]:5.2f}  accel {ys[1]:5.2f}  (posemetrics.py on the BVH)")
                            done += 1
                if ends is not None:
                    fig, _ = cell(cores[0][1], trimmed, method, length, loop, None)
                    print(row("trimmed", fig))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--code", type=Path, help="another tree whose motioncore is the baseline")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--clips", nargs="+", default=None)
    parser.add_argument("--also", nargs="*", default=list(ALSO), help="clips without ends, figures only")
    parser.add_argument("--methods", nargs="+", default=list(METHODS))
    parser.add_argument("--yardstick", type=int, default=0, metavar="N")
    parser.add_argument("--open", action="store_true", help="open cells only (a loop leaves the ends out)")
    args = parser.parse_args(argv)
    if not CORPUS.is_dir():
        print(f"skipped: no corpus at {CORPUS}")
        return 0
    cores = [("this tree", load_core(None))]
    if args.code is not None:
        cores.append(("base", load_core(str(args.code))))
    lengths = QUICK if args.quick else LENGTHS
    loops = (False,) if args.quick or args.open else (False, True)
    worst: dict[str, tuple[float, str]] = {}
    for name in (args.clips if args.clips is not None else list(CLIPS) + list(args.also)):
        run_clip(name, cores, args.methods, lengths, loops, args.yardstick, worst)
    print("\nworst cells (whole file; this tree, and base: --code):")
    for key in sorted(worst):
        print(f"  {key:<34} {worst[key][0]:6.2f}  {worst[key][1]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
