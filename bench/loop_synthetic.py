"""Loop mode on synthetic signals, per channel (issue 12, "Done when": seam ≤ 1.1, overshoot p90 ≤ 0.02).

    .venv/bin/python bench/loop_synthetic.py [--walkers N]

Every synthetic case of ``bench/retime_quality.py`` (a sine, eight harmonic
rows with 5% noise, a decaying pendulum, a coupled pair), plus a heading that
winds through ±180° stored wrapped (one joint's three Euler channels), a noisy
swing (noise 0.1 on a 0.5 swing), and the small walker of
``tests/motioncore/test_retime_properties.py`` (root with a wrapped heading, a
leg, a prop whose position channels carry the noise), retimed in loop mode at
×0.5, ×2 and ×3.3 by ``lct``, ``auto`` and ``harmonic``, beside the loop
baselines ``reparam`` and ``resample`` (the clip played longer and its ends
cross-faded). Rotations are unwrapped before they are measured; the walker's
root X/Z travel is not looped by design (a game applies the reported
velocity) and is left out.

Per channel (GUIDE part 1):

- ``seam``: the step from the loop's last frame to its first over the input's
  largest step (≤ 1.1: the loop closes like an ordinary frame);
- ``seam/own``: that step over the loop's own largest ordinary step, the
  rate-free form: a loop of few cycles plays every step faster or slower by
  ``beta`` (it must hold whole cycles), and then ``seam`` reads ``beta``
  however smooth the seam is;
- ``beta``: the loop's median step over the input's;
- ``overshoot``: how far the loop leaves the input's range, over the range.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from retime_quality import synthetic_clips  # noqa: E402

from motioncore import Motion, retime  # noqa: E402
from motioncore.rotations import unwrap_rotations  # noqa: E402
from tests.motioncore.test_retime_properties import _walker  # noqa: E402

FACTORS = (0.5, 2.0, 3.3)
OURS = ("lct", "auto", "harmonic")
BASELINES = ("reparam", "resample")
FPS = 120.0


def cases(n_walkers: int) -> list[tuple[str, object, list[int]]]:
    """(name, Motion or (data, fps), rows measured)."""
    out: list[tuple[str, object, list[int]]] = []
    for clip in synthetic_clips(np.random.default_rng(0)):
        out.append((clip.name, (clip.x, clip.fps), list(range(clip.x.shape[0]))))
    t = np.arange(600)
    ph = 2 * np.pi * t / 48.7
    wrapped = np.stack([(178 + 25 * np.sin(ph) + 180) % 360 - 180, 10 * np.sin(ph + 0.4), 6 * np.sin(2 * ph)])
    out.append(("wrapped heading P=48.7", Motion.from_fps(
        wrapped, ["Spine.Yrotation", "Spine.Xrotation", "Spine.Zrotation"], fps=FPS), [0, 1, 2]))
    noisy = 0.5 * np.sin(ph) + 0.1 * np.random.default_rng(1).standard_normal(t.size)
    out.append(("noise 0.1 on a 0.5 swing P=48.7", (noisy[None], FPS), [0]))
    rng = np.random.default_rng(2)
    for i in range(n_walkers):
        n, period = int(rng.integers(200, 421)), float(rng.uniform(28, 60))
        m = _walker(n, period, float(rng.uniform(10, 40)), (0.0, 0.02, 0.1)[i % 3], int(rng.integers(2**16)))
        rows = [r for r, c in enumerate(m.channels) if c not in ("Hips.Xposition", "Hips.Zposition")]
        out.append((f"walker n={n} P={period:.1f} noise={(0.0, 0.02, 0.1)[i % 3]}", m, rows))
    return out


def figures(x: np.ndarray, y: np.ndarray) -> dict[str, np.ndarray]:
    dx = np.abs(np.diff(x, axis=-1))
    dy = np.abs(np.diff(y, axis=-1))
    seam = np.abs(y[:, 0] - y[:, -1])
    big = np.maximum(dx.max(axis=-1), 1e-12)
    lo, hi = x.min(axis=-1), x.max(axis=-1)
    over = np.maximum(np.maximum(y.max(axis=-1) - hi, lo - y.min(axis=-1)), 0.0) / np.maximum(hi - lo, 1e-12)
    return {"seam": seam / big, "seam_own": seam / np.maximum(dy.max(axis=-1), 1e-12),
            "beta": np.median(dy, axis=-1) / np.maximum(np.median(dx, axis=-1), 1e-12), "overshoot": over}


def run(source: object, method: str, factor: float) -> tuple[np.ndarray, np.ndarray, str]:
    if isinstance(source, Motion):
        r = retime(source, factor=factor, method=method, loop=True, measure=False)
        return (unwrap_rotations(source.data, source.channels), unwrap_rotations(r.data, source.channels),
                r.report.path)
    data, fps = source
    r = retime(data, fps=fps, factor=factor, method=method, loop=True, measure=False)
    return np.asarray(data), r.data, r.report.path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--walkers", type=int, default=6)
    args = parser.parse_args()
    pooled: dict[str, dict[str, list[float]]] = {}
    print("loop mode on synthetic signals, per channel: worst over the channels of each cell")
    print(f"{'case':42s} {'method':9s} {'factor':>6s} {'seam':>6s} {'seam/own':>8s} {'beta':>6s} "
          f"{'overshoot':>9s}  path")
    for name, source, rows in cases(args.walkers):
        for method in OURS + BASELINES:
            for factor in FACTORS:
                x, y, path = run(source, method, factor)
                f = {k: v for k, v in figures(x[rows], y[rows]).items()}
                pool = pooled.setdefault(method, {})
                for k, v in f.items():
                    pool.setdefault(k, []).extend(v.tolist())
                worst = int(np.argmax(f["seam"]))
                print(f"{name[:42]:42s} {method:9s} {factor:6.1f} {f['seam'].max():6.3f} "
                      f"{f['seam_own'].max():8.3f} {f['beta'][worst]:6.3f} {f['overshoot'].max():9.4f}  {path}")
    print("\npooled over every channel and cell: seam max / p90 | seam/own max | overshoot p90 / max")
    for method, pool in pooled.items():
        seam, own, over = (np.array(pool[k]) for k in ("seam", "seam_own", "overshoot"))
        ok = "" if method in BASELINES else (
            f"  seam ≤ 1.1 {'PASS' if seam.max() <= 1.1 else 'FAIL'}, overshoot p90 ≤ 0.02 "
            f"{'PASS' if np.percentile(over, 90) <= 0.02 else 'FAIL'}")
        print(f"  {method:9s} {seam.max():6.3f} / {np.percentile(seam, 90):6.3f} | {own.max():6.3f} | "
              f"{np.percentile(over, 90):.4f} / {over.max():.4f}{ok}")


if __name__ == "__main__":
    main()
