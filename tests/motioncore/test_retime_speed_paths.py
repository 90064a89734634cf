"""The mechanisms that make the small retime cheap, where they could break.

Name-derived rows are cached and shared (read-only), a Motion built from a
validated one still checks what matters, and the report's cheaper arithmetic
gives numpy's numbers.
"""

from __future__ import annotations

import numpy as np
import pytest

from motioncore import Motion, retime
from motioncore.errors import MotionValidationError
from motioncore.motion import Joint, Skeleton
from motioncore.quality import summarize
from motioncore.root_motion import root_position_rows, split_root_translation
from motioncore.rotations import rotation_rows, unwrap_rotations


def _skeleton() -> Skeleton:
    return Skeleton((
        Joint("Hips", None, (0.0, 0.0, 0.0),
              ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")),
        Joint("Knee", 0, (0.0, -1.0, 0.0), ("Zrotation", "Xrotation", "Yrotation")),
    ))


def _motion(n_frames: int = 90) -> Motion:
    sk = _skeleton()
    t = np.arange(n_frames) / 30.0
    rows = [0.5 * t, 1.0 + 0.1 * np.sin(2 * np.pi * t), 0.2 * np.cos(2 * np.pi * t)]
    rows += [170.0 * np.sin(2 * np.pi * t + k) for k in range(6)]
    return Motion(np.array(rows), sk.channel_names(), 1 / 30.0, skeleton=sk)


def test_cached_rows_are_shared_read_only_and_equal_to_a_fresh_scan() -> None:
    names = _skeleton().channel_names()
    rows = rotation_rows(names)
    assert rows.tolist() == [i for i, c in enumerate(names) if c.endswith("rotation")]
    assert rotation_rows(list(names)) is rows  # one array per distinct names
    with pytest.raises(ValueError):
        rows[0] = 7  # a caller cannot corrupt what the next one gets
    assert rotation_rows(names).tolist() == [3, 4, 5, 6, 7, 8]
    other = names[:3] + ("Hips.Wrotation",) + names[4:]
    assert rotation_rows(other).tolist() == [3, 4, 5, 6, 7, 8]
    assert rotation_rows(names[:3]).tolist() == []

    pos = root_position_rows(names)
    assert pos.tolist() == [0, 1, 2] and not pos.flags.writeable
    assert root_position_rows(names, joints=["Knee"]).tolist() == []
    assert root_position_rows(("Root.Xposition",) + names[1:]).tolist() == [0]


def test_users_of_the_cached_rows_still_write_only_their_own_arrays() -> None:
    m = _motion()
    names = m.channels
    data = np.array(m.data)
    data[3, 10:] += 360.0
    out = unwrap_rotations(data, names)
    assert np.abs(np.diff(out[3])).max() < 180.0
    split = split_root_translation(m)
    assert split.rows.tolist() == [0, 1, 2]
    np.testing.assert_allclose(split.trend + split.residual, m.data, rtol=0, atol=1e-12)
    assert rotation_rows(names).tolist() == [3, 4, 5, 6, 7, 8]


def test_with_data_keeps_the_checks_that_matter() -> None:
    m = _motion()
    good = m.with_data(m.data[:, ::2])
    assert good.channels == m.channels and good.skeleton is m.skeleton
    assert good.data.dtype == np.float64 and not good.data.flags.writeable
    bad = np.array(m.data)
    bad[2, 5] = np.nan
    with pytest.raises(MotionValidationError, match="non-finite"):
        m.with_data(bad)
    with pytest.raises(MotionValidationError, match="channel names"):
        m.with_data(m.data[:4])
    with pytest.raises(MotionValidationError, match="shape"):
        m.with_data(m.data[0])
    with pytest.raises(MotionValidationError, match="numeric"):
        m.with_data([["a"] * 3] * 9)
    with pytest.raises(MotionValidationError, match="duplicate"):
        Motion(np.zeros((2, 3)), ["A.Xrotation", "A.Xrotation"], 0.1)
    with pytest.raises(MotionValidationError, match="skeleton"):
        Motion(m.data, m.channels[::-1], m.frame_time, skeleton=m.skeleton)


def test_retime_at_factor_one_gives_the_input_back_bit_for_bit() -> None:
    # Issue 12: factor 1 (open) returns the input for every method; the output
    # is no longer wrapped into (−180, 180] (its branch follows the input's).
    m = _motion()
    data = np.array(m.data)
    data[4] = 0.0
    data[4, ::2] = -0.0
    data[5, 7] = -179.5
    data[6, 9] = 180.0
    for method in ("auto", "lct", "reparam", "resample", "harmonic"):
        res = retime(m.with_data(data), factor=1.0, method=method)
        np.testing.assert_array_equal(res.data, data)
        assert res.report.path == "identity"


@pytest.mark.parametrize("size", [1, 2, 3, 10, 11, 96, 97, 300])
def test_summarize_is_numpys_median_and_percentile(size: int) -> None:
    # The report's summaries sort in place and interpolate on Python floats.
    rng = np.random.default_rng(size)
    v = rng.standard_normal(size) * 10.0 ** rng.uniform(-6, 6, size)
    with_nan = np.concatenate([v, [np.nan, np.inf, -np.inf]])
    before = with_nan.copy()
    s = summarize(with_nan)
    np.testing.assert_array_equal(with_nan, before)  # the caller's values untouched
    assert s == {"median": float(np.median(v)), "p90": float(np.percentile(v, 90)),
                 "max": float(v.max()), "n": size}
    assert all(type(s[k]) is float for k in ("median", "p90", "max"))
