"""Synthetic signals shared by the tests and the benches (bench/ imports them)."""

from __future__ import annotations

import numpy as np


def skeleton_like(n_channels: int, n_frames: int, period_frames: float, *, seed: int = 0,
                  noise: float = 0.05, offset: float = 0.0) -> np.ndarray:
    """Mocap-like rows (n_channels, n_frames): three harmonics of one shared
    cycle of ``period_frames`` (relative sizes 1, 0.4, 0.15, each row's
    amplitudes drawn from 1–30, random phases), plus ``noise`` × each row's
    standard deviation of white noise, plus a constant drawn from
    ±``offset`` per row (none at 0)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_frames)
    x = np.zeros((n_channels, n_frames))
    for k, rel in enumerate((1.0, 0.4, 0.15), start=1):
        amp = rel * rng.uniform(1.0, 30.0, (n_channels, 1))
        x += amp * np.sin(2 * np.pi * k * t / period_frames + rng.uniform(0, 2 * np.pi, (n_channels, 1)))
    x += noise * x.std(axis=1, keepdims=True) * rng.standard_normal(x.shape)
    if offset:
        x += rng.uniform(-offset, offset, (n_channels, 1))
    return x



def _walker_bvh(legs: int, frame_time: float) -> str:
    """The walker's hierarchy (Hips and ``legs`` thighs) and one frame of zeros."""
    thighs = "".join(
        f" JOINT {side}UpLeg\n {{\n  OFFSET {x} 0 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n"
        f"  End Site\n  {{\n   OFFSET 0 -45 0\n  }}\n }}\n"
        for side, x in (("Left", 10), ("Right", -10))[:legs])
    return ("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n"
            " CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
            f"{thighs}}}\nMOTION\nFrames: 1\nFrame Time: {frame_time!r}\n"
            + " ".join(["0"] * (6 + 3 * legs)) + "\n")


def walker(n_frames: int, period_frames: float, *, fps: float = 120.0, seed: int = 0,
           legs: int = 2, noise_deg: float = 0.2, root_noise_deg: float = 0.02):
    """A steady walker as a :class:`motioncore.Motion` [shape=(6 + 3·legs, n_frames)]:
    Hips (travelling along X at 1.2 hip heights a second, bobbing twice a
    stride, swaying) and ``legs`` (1 or 2) thighs swinging in anti-phase (three
    harmonics of one stride of ``period_frames``, with a little pitch and
    twist), plus white noise of ``noise_deg`` degrees on the thighs' rotations
    and ``root_noise_deg`` on the root's (its turning rate reads the heading's
    noise times the frame rate)."""
    import motioncore

    rng = np.random.default_rng(seed)
    phase = 2 * np.pi * np.arange(n_frames) / period_frames
    swing = 30 * np.sin(phase) + 6 * np.sin(2 * phase + 0.7) + 2 * np.sin(3 * phase + 1.9)
    data = np.zeros((12, n_frames))
    data[0] = 1.2 * 45 * np.arange(n_frames) / fps
    data[1] = 45 + 1.5 * np.cos(2 * phase)
    data[3] = 3 * np.sin(phase + 0.3)
    data[4] = 2 * np.sin(2 * phase + 0.4)
    data[5] = 5 * np.sin(phase)
    data[6], data[9] = 4 * np.sin(2 * phase), -4 * np.sin(2 * phase)
    data[7], data[10] = swing, -swing
    data[8], data[11] = 3 * np.sin(phase + 1.1), -3 * np.sin(phase + 1.1)
    data[3:6] += root_noise_deg * rng.standard_normal((3, n_frames))
    data[6:] += noise_deg * rng.standard_normal((6, n_frames))
    data = data[: 6 + 3 * legs]
    parsed = motioncore.parse_bvh(_walker_bvh(legs, 1.0 / fps))
    return motioncore.Motion(data=data, channels=parsed.channels, frame_time=1.0 / fps,
                             skeleton=parsed.skeleton)


def two_joint_sine(n_frames: int, *, hips_height: float) -> np.ndarray:
    """(9, n_frames) rows of a Hips (XYZ position, three rotations) and a thigh
    (three rotations): the Hips travel 0.1 a frame at ``hips_height``, and the
    Hips' and thigh's first rotation swing as 10° and 30° sines of period 20π frames."""
    phase = np.arange(n_frames) / 10.0
    data = np.zeros((9, n_frames))
    data[0] = 0.1 * np.arange(n_frames)
    data[1] = hips_height
    data[3] = 10 * np.sin(phase)
    data[6] = 30 * np.sin(phase)
    return data
