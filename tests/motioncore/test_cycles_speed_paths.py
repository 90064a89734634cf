"""The per-names and per-length caches of motioncore.cycles (speed paths).

They hand out shared arrays: a caller that wrote to one would change every
later detection, so they must be read-only, and the cached path must give what
a fresh computation gives.
"""

import numpy as np
import pytest

from motioncore import detect_cycles
from motioncore.cycles import _channel_meta, _root_position_rows, _window_coarse_ac, _window_terms


def _names() -> tuple[str, ...]:
    names = ["Hips.Xposition", "Hips.Yposition", "Hips.Zposition"]
    for joint in ("Hips", "LeftUpLeg", "RightUpLeg"):
        names += [f"{joint}.Zrotation", f"{joint}.Xrotation", f"{joint}.Yrotation"]
    return tuple(names + ["LeftFoot.Xposition", "extra"])


def test_cached_arrays_are_read_only() -> None:
    meta = _channel_meta(_names())
    arrays = [meta.is_rot, *(rows for _, rows in meta.kind_rows),
              *(rows for _, rows in meta.position_joints)]
    if isinstance(meta.rot_rows, np.ndarray):
        arrays.append(meta.rot_rows)
    arrays += [a for a in _window_terms(50)[1:]] + [_window_coarse_ac(50, 10)]
    for a in arrays:
        with pytest.raises(ValueError):
            a[...] = 0


def test_channel_meta_matches_the_names() -> None:
    names = _names()
    meta = _channel_meta(names)
    assert meta.is_rot.tolist() == [n.endswith("rotation") for n in names]
    assert meta.rot_rows == slice(3, 12)  # contiguous: a view, no gather
    assert [k for k, _ in meta.kind_rows] == ["other", "position", "rotation"]
    assert dict((k, r.tolist()) for k, r in meta.kind_rows)["position"] == [0, 1, 2, 12]
    data = np.zeros((len(names), 20))
    assert _root_position_rows(data, names).size == 0  # nothing moves
    data[12] = np.arange(20)
    assert _root_position_rows(data, names).tolist() == [12]  # the first joint that moves
    data[1] = np.sin(np.arange(20))
    assert _root_position_rows(data, names).tolist() == [0, 1, 2]


def test_repeated_detection_is_unchanged_by_the_caches() -> None:
    rng = np.random.default_rng(1)
    names = _names()
    t = np.arange(96)
    x = np.sin(2 * np.pi * t / 24.0 + rng.uniform(0, 6, (len(names), 1))) * 20.0
    x[:3] += 0.5 * t  # the root travels
    x += 0.01 * rng.standard_normal(x.shape)
    first = detect_cycles(x, fps=30.0, channels=names, track=False, per_channel=False).to_dict()
    _channel_meta.cache_clear()
    _window_terms.cache_clear()
    _window_coarse_ac.cache_clear()
    again = detect_cycles(x, fps=30.0, channels=names, track=False, per_channel=False).to_dict()
    cached = detect_cycles(x, fps=30.0, channels=list(names), track=False, per_channel=False).to_dict()
    assert first == again == cached


def test_circular_steps_are_np_diffs_with_the_wrap() -> None:
    from motioncore.cycles import _circular_steps

    rng = np.random.default_rng(2)
    u = rng.standard_normal((5, 9))
    for rows in (u, u[:, ::2], u.T):  # also non-contiguous inputs
        forward = _circular_steps(rows, forward=True)
        backward = _circular_steps(rows, forward=False)
        assert np.array_equal(forward, np.diff(rows, axis=1, append=rows[:, :1]))
        assert np.array_equal(backward, np.diff(rows, axis=1, prepend=rows[:, -1:]))


def test_unwrap_test_ignores_the_jump_between_rows() -> None:
    from motioncore.cycles import _unwrapped
    from motioncore.rotations import unwrap_rotations

    t = np.linspace(0.0, 1.0, 12)
    # Row 0 ends near +170, row 1 starts near -170: a 340° difference across
    # the end of a row, which is no step; nothing to unwrap.
    x = np.stack([170.0 * t, -170.0 + 10.0 * t, 5.0 * t])
    assert _unwrapped(x, slice(0, 2)) is x
    assert _unwrapped(x, np.array([0, 1])) is x
    # A real wrap inside a row is found, and unwrapped as np.unwrap does.
    y = x.copy()
    y[1, 6:] += 300.0
    names = ("a.Xrotation", "b.Xrotation", "c.Xposition")
    assert np.array_equal(_unwrapped(y, slice(0, 2)), unwrap_rotations(y, names))
