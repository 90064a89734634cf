"""What the planted-feet stage costs: ``plant_feet`` alone beside the whole ``retime``.

For corpus clips with a skeleton (BVH in, as the service reads them), at ×2
open and loop: the median of several runs of ``retime(motion, factor=2)``
(which includes the stage) and of ``plant_feet(motion, output)`` on its
output, and their ratio. The (96, 7200) array of ``bench/retime_speed.py``
has channel names but no skeleton, so the stage does not run there.

With ``--code DIR`` the same two timings by another checkout's ``motioncore``
(``DIR/motioncore``, e.g. ``git archive main motioncore | tar -x -C DIR``),
interleaved with ours run by run, so "before" and "after" come from one run;
``--warm`` adds the warm retime (``prepare_retime`` plan, 600/524 of the
clip's frames out, as the service bench asks of the CMU walk) per clip: what
a game server's request costs once its clip is analysed.

Times are this process's CPU time (``time.process_time``): on a shared machine
the wall clock also counts other processes' time slices.

Run:  .venv/bin/python bench/foot_contact_speed.py  [--repeat 7] [--corpus DIR] [--code DIR] [--warm]
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script: the baseline loader lives beside it
    sys.path.insert(0, str(ROOT))

import motioncore  # noqa: E402
from bench.retime_speed import load_checkout  # noqa: E402

CLIPS = ("cmu_12_01_walk", "mixamo_walk_in_circle_60fps", "pfnn_LocomotionFlat04_000_jog",
         "pfnn_NewCaptures10_000_walk", "xia_old_13_000_run")
DEFAULT_CORPUS = ROOT.parent / "shared" / "corpus"
WARM_SCALE = 600 / 524  # bench/service.py's warm walk: 524 frames in, 600 out


def median_times(fns: dict[str, object], repeat: int) -> dict[str, float]:
    """Median CPU seconds of each function, interleaved run by run."""
    times: dict[str, list[float]] = {label: [] for label in fns}
    for _ in range(repeat):
        for label, fn in fns.items():
            t = time.process_time()
            fn()
            times[label].append(time.process_time() - t)
    return {label: float(np.median(v)) for label, v in times.items()}


def cases(pkg, path: Path, warm: bool):
    """(mode, frames out, {figure: callable}) for one package and clip."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        motion = pkg.read_bvh(path)
    plant_feet = sys.modules[f"{pkg.__name__}.foot_contact"].plant_feet
    for loop in (False, True):
        out = pkg.retime(motion, factor=2.0, loop=loop).data
        yield ("loop" if loop else "open"), out.shape[1], {
            "retime": lambda loop=loop: pkg.retime(motion, factor=2.0, loop=loop),
            "stage": lambda out=out, loop=loop: plant_feet(motion, out, loop=loop)}
    if warm:
        plan = pkg.prepare_retime(motion)
        n_out = round(WARM_SCALE * motion.n_frames)
        yield "warm", n_out, {"retime": lambda: pkg.retime(motion, frames=n_out, plan=plan)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--corpus", type=Path, default=DEFAULT_CORPUS)
    parser.add_argument("--code", type=Path, help="also time this checkout's motioncore (the baseline)")
    parser.add_argument("--warm", action="store_true", help="also the warm retime with its plan")
    args = parser.parse_args(argv)
    packages = {"ours": motioncore}
    if args.code:
        packages["baseline"] = load_checkout(args.code.resolve())
    print(f"{'clip':34s} {'mode':5s} {'frames out':>10s} {'retime ms':>10s} {'stage ms':>9s} {'share':>6s}"
          + ("   baseline retime / stage ms, ours against it" if args.code else ""))
    for name in CLIPS:
        path = args.corpus / f"{name}.bvh"
        if not path.is_file():
            print(f"{name}: not in the corpus, skipped")
            continue
        per_pkg = {label: list(cases(pkg, path, args.warm)) for label, pkg in packages.items()}
        for k, (mode, n_out, fns) in enumerate(per_pkg["ours"]):
            timed = median_times({(label, fig): fn for label, runs in per_pkg.items()
                                  for fig, fn in runs[k][2].items()}, args.repeat)
            t_all, t_stage = timed[("ours", "retime")], timed.get(("ours", "stage"))
            line = (f"{name:34s} {mode:5s} {n_out:10d} {1e3 * t_all:10.1f} "
                    + (f"{1e3 * t_stage:9.1f} {t_stage / t_all:6.0%}" if t_stage is not None
                       else f"{'':9s} {'':6s}"))
            if args.code:
                b_all, b_stage = timed[("baseline", "retime")], timed.get(("baseline", "stage"))
                line += f"   {1e3 * b_all:7.1f} / " + (f"{1e3 * b_stage:5.1f}" if b_stage else "  —  ")
                line += f"   retime {t_all / b_all - 1:+.1%}"
                if b_stage:
                    line += f", stage {t_stage / b_stage - 1:+.1%}"
            print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
