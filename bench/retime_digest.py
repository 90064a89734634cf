"""Is a retime's answer unchanged? sha256 of 5 corpus clips × 3 retimes each.

For each clip, warm (with its ``prepare_retime`` plan, as the service answers)
and cold (without), three retimes: an open stretch, an open compression by
duration, and a loop; the loop is also brought to another output frame rate
(``motioncore.frame_rate``, as ``fps`` does in the service). Hashed: the output
channels' bytes, the frame-rate changed channels' bytes and the report
(``to_dict()`` as JSON, keys sorted), so a change to the floats, the notes or
the quality figures shows.

- Printed: one sha256 per retime and one over all of them.
- ``--code DIR``: the same retimes by another checkout's ``motioncore``
  (``DIR/motioncore``, imported under another package name), compared: identical,
  or the largest change relative to each channel's range (and which report
  fields differ), so "the answer is bit-identical" or "within 1e-9 relative"
  is a line of this script's output, e.g.
  ``git archive main motioncore | tar -x -C /tmp/base`` then ``--code /tmp/base``.

Skips (exit 0, says so) when ``../shared/corpus`` is absent.

Run:  .venv/bin/python bench/retime_digest.py [--code DIR] [--no-cold]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT.parent / "shared" / "corpus"
# (clip, [(retime keyword arguments, output fps or None)]): real walks, a turning
# walk, a pace-varying capture and a short run; open ×2, open by duration, loop.
CASES = [
    ("cmu_12_01_walk.bvh", [({"factor": 2.0}, None), ({"frames": 600}, None),
                            ({"factor": 1.6, "loop": True}, 30.0)]),
    ("mixamo_walk_in_circle_60fps.bvh", [({"factor": 0.5}, None), ({"duration_s": 7.3}, None),
                                         ({"factor": 2.0, "loop": True}, 24.0)]),
    ("pfnn_LocomotionFlat09_000_jog_run_walk.bvh", [({"factor": 3.3}, None), ({"factor": 0.5}, None),
                                                    ({"duration_s": 3.7, "loop": True}, 30.0)]),
    ("xia_angry_13_000_run.bvh", [({"factor": 2.0}, None), ({"factor": 0.7}, 60.0),
                                  ({"factor": 3.3, "loop": True}, None)]),
    ("cmu_08_01_walk_cgspeed_dme.bvh", [({"factor": 0.5}, None), ({"factor": 1.37}, 30.0),
                                        ({"factor": 2.0, "loop": True}, None)]),
]


def load_core(code_dir: str | None) -> ModuleType:
    """``motioncore`` of this tree, or of ``code_dir`` (``retime_speed.load_checkout``:
    under the name ``motioncore_baseline``)."""
    if code_dir is None:
        sys.path.insert(0, str(ROOT))
        import motioncore
        return motioncore
    sys.path.insert(0, str(ROOT / "bench"))
    from retime_speed import load_checkout
    return load_checkout(Path(code_dir))


def answers(core: ModuleType, cold: bool) -> dict[str, tuple[np.ndarray, np.ndarray | None, str]]:
    """(output channels, frame-rate changed channels or None, report JSON) by case name."""
    retime_mod = sys.modules[core.__name__ + ".retime"]
    frame_rate = sys.modules.get(core.__name__ + ".frame_rate") or __import__(
        core.__name__ + ".frame_rate", fromlist=["x"])
    out: dict[str, tuple[np.ndarray, np.ndarray | None, str]] = {}
    for name, retimes in CASES:
        motion = core.parse_bvh((CORPUS / name).read_text())
        plans = {False: retime_mod.prepare_retime(motion)}
        for kwargs, fps in retimes:
            for warm in (True, False) if cold else (True,):
                plan = plans[False] if warm else None
                result = retime_mod.retime(motion, plan=plan, **kwargs)
                report: dict[str, Any] = result.report.to_dict()
                changed = None
                if fps is not None:
                    fr = frame_rate.plan_frame_rate(result.motion, fps=fps, ends=result.ends)
                    changed = np.asarray(frame_rate.apply_frame_rate(result.motion, fr).data)
                    report = {**report, "frame_rate": fr.to_dict()}
                key = f"{name} {kwargs} fps={fps} {'warm' if warm else 'cold'}"
                out[key] = (np.asarray(result.data), changed, json.dumps(report, sort_keys=True,
                                                                           default=str))
    return out


def digest(a: tuple[np.ndarray, np.ndarray | None, str]) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(a[0], dtype=np.float64).tobytes())
    if a[1] is not None:
        h.update(np.ascontiguousarray(a[1], dtype=np.float64).tobytes())
    h.update(a[2].encode())
    return h.hexdigest()


def relative_change(a: np.ndarray, b: np.ndarray) -> float:
    """Largest |a − b| over each channel's range in ``b`` (1 where the shapes differ)."""
    if a.shape != b.shape:
        return 1.0
    span = np.maximum(np.ptp(b, axis=1), 1e-12)[:, None]
    return float((np.abs(a - b) / span).max()) if a.size else 0.0


def report_diff(a: str, b: str) -> list[str]:
    da, db = json.loads(a), json.loads(b)

    def walk(x: Any, y: Any, at: str) -> list[str]:
        if isinstance(x, dict) and isinstance(y, dict):
            return [d for k in sorted(set(x) | set(y)) for d in walk(x.get(k), y.get(k), f"{at}.{k}")]
        if isinstance(x, list) and isinstance(y, list) and len(x) == len(y):
            return [d for i, (p, q) in enumerate(zip(x, y)) for d in walk(p, q, f"{at}[{i}]")]
        if x != y:
            if isinstance(x, float) and isinstance(y, float):
                return [f"{at}: {y!r} → {x!r} (rel {abs(x - y) / max(abs(y), 1e-300):.2g})"]
            return [f"{at}: {y!r} → {x!r}"]
        return []
    return walk(da, db, "report")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--code", help="another checkout whose motioncore to compare against")
    parser.add_argument("--no-cold", action="store_true", help="only the warm retimes (with a plan)")
    args = parser.parse_args(argv)
    if not CORPUS.is_dir():
        print(f"skipped: {CORPUS} is absent")
        return 0
    ours = answers(load_core(None), not args.no_cold)
    theirs = answers(load_core(args.code), not args.no_cold) if args.code else None
    total, same = hashlib.sha256(), True
    for key, a in ours.items():
        d = digest(a)
        total.update(d.encode())
        line = f"{d[:16]}  {key}"
        if theirs is not None:
            b = theirs[key]
            if digest(b) == d:
                line += "  identical"
            else:
                same = False
                rel = max(relative_change(a[0], b[0]),
                          0.0 if a[1] is None else relative_change(a[1], b[1]))  # type: ignore[arg-type]
                fields = report_diff(a[2], b[2])
                line += f"  DIFFERS: channels {rel:.3g} of range; report fields {len(fields)}"
                line += "".join(f"\n      {f}" for f in fields[:8])
        print(line)
    print(f"all {len(ours)} retimes: sha256 {total.hexdigest()}")
    if theirs is not None:
        print("bit-identical to --code" if same else "NOT bit-identical to --code (see above)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
