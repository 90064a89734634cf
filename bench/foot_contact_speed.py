"""What the planted-feet stage costs: ``plant_feet`` alone beside the whole ``retime``.

For corpus clips with a skeleton (BVH in, as the service reads them), at ×2
open and loop: the median of several runs of ``retime(motion, factor=2)``
(which includes the stage) and of ``plant_feet(motion, output)`` on its
output, and their ratio. The (96, 7200) array of ``bench/retime_speed.py``
has channel names but no skeleton, so the stage does not run there.

Run:  .venv/bin/python bench/foot_contact_speed.py  [--repeat 5] [--corpus DIR]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from motioncore import read_bvh, retime
from motioncore.foot_contact import plant_feet

CLIPS = ("cmu_12_01_walk", "mixamo_walk_in_circle_60fps", "pfnn_LocomotionFlat04_000_jog",
         "pfnn_NewCaptures10_000_walk", "xia_old_13_000_run")
DEFAULT_CORPUS = Path(__file__).resolve().parents[1].parent / "shared" / "corpus"


def median_time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--corpus", type=Path, default=DEFAULT_CORPUS)
    args = parser.parse_args(argv)
    print(f"{'clip':34s} {'mode':5s} {'frames out':>10s} {'retime ms':>10s} {'stage ms':>9s} {'share':>6s}")
    for name in CLIPS:
        path = args.corpus / f"{name}.bvh"
        if not path.is_file():
            print(f"{name}: not in the corpus, skipped")
            continue
        motion = read_bvh(path)
        for loop in (False, True):
            out = retime(motion, factor=2.0, loop=loop).data
            t_all = median_time(lambda: retime(motion, factor=2.0, loop=loop), args.repeat)
            t_stage = median_time(lambda: plant_feet(motion, out, loop=loop), args.repeat)
            print(f"{name:34s} {'loop' if loop else 'open':5s} {out.shape[1]:10d} "
                  f"{1e3 * t_all:10.1f} {1e3 * t_stage:9.1f} {t_stage / t_all:6.0%}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
