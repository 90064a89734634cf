"""Corpus-style synthetic motions for the scale-out test and ``bench/scale.py``."""

from __future__ import annotations

import numpy as np

from motioncore import Joint, Motion, Skeleton, format_bvh

__all__ = ["synthetic_walk"]


def synthetic_walk(n_frames: int, period_frames: float, *, seed: int, fps: float = 30.0) -> bytes:
    """A BVH walk: 5 joints, 18 channels, periodic rotations (fundamental
    ``period_frames`` plus its 2nd harmonic) and seeded noise; root drifts forward."""
    rng = np.random.default_rng(seed)
    rot = ("Zrotation", "Xrotation", "Yrotation")
    skeleton = Skeleton((
        Joint("Hips", None, (0.0, 90.0, 0.0), ("Xposition", "Yposition", "Zposition", *rot)),
        Joint("LeftUpLeg", 0, (10.0, 0.0, 0.0), rot),
        Joint("LeftLeg", 1, (0.0, -45.0, 0.0), rot, end_site=(0.0, -40.0, 0.0)),
        Joint("RightUpLeg", 0, (-10.0, 0.0, 0.0), rot),
        Joint("RightLeg", 3, (0.0, -45.0, 0.0), rot, end_site=(0.0, -40.0, 0.0)),
    ))
    n_channels = len(skeleton.channel_names())
    t = np.arange(n_frames)
    w = 2 * np.pi / period_frames
    phases = rng.uniform(0, 2 * np.pi, n_channels)
    amps = rng.uniform(2.0, 30.0, n_channels)
    data = amps[:, None] * np.sin(w * t[None, :] + phases[:, None])
    data += 0.3 * amps[:, None] * np.sin(2 * w * t[None, :] + 2 * phases[:, None])
    data += rng.normal(0.0, 0.2, data.shape)
    data[0] = 0.08 * t
    data[1] += 90.0
    return format_bvh(Motion(data, skeleton.channel_names(), 1.0 / fps, skeleton)).encode()
