"""A loop delivered at an output fps: its seam step, beside the ways it could be made, same run.

    .venv/bin/python bench/loop_fps_seam.py            # the clips below (needs ../shared/corpus)

For each clip, duration and fps, three 30/60 fps loops of the same request:

- **ours**: what ``POST /v1/retime`` with ``loop`` and ``fps`` runs, called as the
  service calls it (``OPERATIONS["retime"].execute``): the loop is made at the
  input rate in a length the rate ratio divides (111 frames at 30 fps of a 120
  fps capture: 444), then every 4th frame is copied;
- **circle**: the loop made at the asked length (445) and sampled in equal
  steps around its period (``resample_frame_rate(loop=True)``: interpolated);
- **open** (before): the loop at the asked length decimated as an open clip.

Figures (forward kinematics, joint positions relative to the root in its
heading frame; a step is the mean joint displacement between consecutive
frames, the last to the first included): the seam step over the median step,
the seam over the mean of its two neighbouring steps (1 = no hitch, no
stall: a walk's steps change smoothly with its phase), the output's frames,
and the loop's period (input frames / input rate) against its duration at fps.
Pose figures by the yardstick: ``../shared/yardstick/posemetrics.py IN OUT --loop``
on the files this script writes with ``--write DIR`` (IN: the input decimated).
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from motioncore import Motion, read_bvh, retime, write_bvh  # noqa: E402
from motioncore.frame_rate import resample_frame_rate  # noqa: E402
from motioncore.kinematics import forward_kinematics, heading_frame_positions  # noqa: E402
from service.operations import OPERATIONS  # noqa: E402

CORPUS = ROOT.parent / "shared" / "corpus"
CASES = [("cmu_12_01_walk", 30.0, [3.70, 3.71, 3.72, 3.73, 5.49]),
         ("pfnn_NewCaptures10_000_walk", 30.0, [11.01]),
         ("pfnn_NewCaptures10_000_walk", 60.0, [11.01]),
         ("pfnn_LocomotionFlat04_000_jog", 60.0, [9.08]),
         # Above the input's rate (sampled on the circle past the last frame, ours too):
         ("cmu_12_01_walk", 144.0, [3.71]),
         ("mixamo_walk_in_circle_60fps", 120.0, [7.3])]


def seam_figures(motion: Motion) -> tuple[float, float]:
    pose = heading_frame_positions(forward_kinematics(motion))
    steps = np.sqrt(((np.roll(pose, -1, axis=0) - pose) ** 2).sum(axis=-1)).mean(axis=-1)
    return float(steps[-1] / np.median(steps)), float(steps[-1] / (0.5 * (steps[-2] + steps[0])))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--write", type=Path, help="write each output (and the input at fps) here as BVH")
    args = parser.parse_args()
    if not CORPUS.is_dir():
        print(f"skipped: no corpus at {CORPUS}")
        return
    print(f"{'clip':30} {'fps':>4} {'dur':>6} {'way':7} {'frames':>6} {'seam/med':>8} {'seam/nb':>7} "
          f"{'period s':>8} {'dur s':>6}")
    for name, fps, durations in CASES:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            motion = read_bvh(CORPUS / f"{name}.bvh")
        k = int(round(motion.fps / fps))
        if args.write:
            args.write.mkdir(parents=True, exist_ok=True)
            write_bvh(Motion(motion.data[:, ::k], motion.channels, motion.frame_time * k, motion.skeleton),
                      args.write / f"{name}_in_{fps:g}.bvh")
        for duration in durations:
            asked = retime(motion, duration_s=duration, loop=True).motion
            served = OPERATIONS["retime"].execute({"duration_s": duration, "loop": True, "fps": fps},
                                                  store=None, progress=lambda p: None, motion=motion)
            made = served.motion  # at fps; its loop at the input rate lasted frame_rate's duration_s
            ways = {"ours": (None, made),
                    "circle": (asked, resample_frame_rate(asked, fps=fps, loop=True)),
                    "open": (asked, resample_frame_rate(asked, fps=fps, ends=None))}
            for way, (loop, out) in ways.items():
                ratio, to_neighbours = seam_figures(out)
                period = (served.fields["report"]["n_frames_out"] if loop is None else loop.n_frames) / motion.fps
                print(f"{name:30} {fps:4g} {duration:6.2f} {way:7} {out.n_frames:6d} {ratio:8.3f} "
                      f"{to_neighbours:7.3f} {period:8.4f} {out.n_frames / fps:6.3f}")
                if args.write:
                    write_bvh(out, args.write / f"{name}_{duration:g}_{fps:g}_{way}.bvh")


if __name__ == "__main__":
    main()
