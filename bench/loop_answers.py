"""Every corpus clip, and excerpts of one stride or so, retimed by this tree and
by another: are the answers the same?

Wider than ``bench/retime_digest.py`` (5 clips × 3 retimes) where the
short-clip searches matter: each of the 28 corpus clips and 16 excerpts
(parts of a stride, 1.1-2 strides: the closure test's and the cycle search's
cases, ``tests/motioncore/test_fragment_cycles.py``) retimed ×2, ×0.5, and
looped to 1 s and to 3.7 s, cold (``method="auto"``), by this tree and by
``--code DIR``'s ``motioncore`` (e.g. ``git archive main motioncore | tar -x
-C /tmp/base``). Printed: one line per answer that differs (the output
channels' largest change over a channel's range, and the report fields that
differ), then the count of identical answers. An error (a 422's
ParameterError) counts as an answer: the same error and message, or not.

Skips (exit 0, says so) when ``../shared/corpus`` is absent. About 2 minutes
for this tree; the baseline may take longer (main's cycle searches: 10 min).

Run:  .venv/bin/python bench/loop_answers.py --code DIR
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from types import ModuleType

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT.parent / "shared" / "corpus"
sys.path.insert(0, str(ROOT / "bench"))
from retime_digest import load_core, relative_change, report_diff  # noqa: E402

# (clip, first frame, frames): parts of a stride and excerpts of 1.1-2 strides.
EXCERPTS = [
    ("cmu_12_01_walk", 0, 15), ("cmu_12_01_walk", 100, 60), ("cmu_12_01_walk", 100, 120),
    ("cmu_12_01_walk", 0, 305), ("cmu_08_01_walk_cgspeed_dme", 0, 200),
    ("mixamo_walk_in_circle_60fps", 150, 61), ("mixamo_walk_in_circle_60fps", 0, 46),
    ("mixamo_walk_in_circle_60fps", 400, 99), ("mixamo_walk_in_circle_60fps", 400, 91),
    ("pfnn_NewCaptures10_000_walk", 1000, 103), ("pfnn_NewCaptures10_000_walk", 1000, 116),
    ("pfnn_NewCaptures10_000_walk", 1000, 168), ("pfnn_NewCaptures10_000_walk", 1700, 155),
    ("pfnn_LocomotionFlat04_000_jog", 300, 117), ("xia_neutral_01_000_walk", 100, 172),
    ("bandai_dataset-1_run_normal_001", 0, None),
]
RETIMES = [{"factor": 2.0}, {"factor": 0.5}, {"duration_s": 1.0, "loop": True},
           {"duration_s": 3.7, "loop": True}]


def answers(core: ModuleType) -> dict[str, object]:
    """{case: (data, report JSON) or the error's words}."""
    retime_mod = sys.modules[core.__name__ + ".retime"]
    cases = [(p.stem, 0, None) for p in sorted(CORPUS.glob("*.bvh"))] + EXCERPTS
    out: dict[str, object] = {}
    for name, first, frames in cases:
        motion = core.read_bvh(CORPUS / f"{name}.bvh")
        if frames is not None:
            motion = motion.with_data(motion.data[:, first : first + frames])
        for kwargs in RETIMES:
            key = f"{name}[{first}:{'' if frames is None else first + frames}] {kwargs}"
            try:
                r = retime_mod.retime(motion, **kwargs)
                out[key] = (np.asarray(r.data), json.dumps(r.report.to_dict(), sort_keys=True,
                                                           default=str))
            except ValueError as e:  # the core's errors
                out[key] = f"{type(e).__name__}: {e}"
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--code", required=True, help="another checkout whose motioncore to compare against")
    args = parser.parse_args(argv)
    if not CORPUS.is_dir():
        print(f"skipped: {CORPUS} is absent")
        return 0
    ours, theirs = answers(load_core(None)), answers(load_core(args.code))
    same = 0
    for key, a in ours.items():
        b = theirs[key]
        if isinstance(a, str) or isinstance(b, str):
            if a == b:
                same += 1
            else:
                print(f"{key}: {a if isinstance(a, str) else 'an answer'} | theirs: "
                      f"{b if isinstance(b, str) else 'an answer'}")
            continue
        data_same = a[0].shape == b[0].shape and np.array_equal(a[0], b[0])
        fields = report_diff(a[1], b[1])
        if data_same and not fields:
            same += 1
            continue
        data = "data identical" if data_same else f"data changes by {relative_change(a[0], b[0]):.2g} of a range"
        print(f"{key}: {data}; report: " + ("same" if not fields else "; ".join(f[:240] for f in fields)))
    print(f"{same} of {len(ours)} answers identical (data and report)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
