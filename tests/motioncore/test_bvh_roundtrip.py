"""Property: random skeletons, channel orders and values survive BVH and JSON round trips."""

from __future__ import annotations

import json
import string

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from motioncore import Joint, Motion, Skeleton, format_bvh, motion_from_json, motion_to_json, parse_bvh

CHANNELS = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")
NAME_CHARS = string.ascii_letters + string.digits + ":_-.|[]()"
finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)
offsets = st.tuples(finite, finite, finite)


@st.composite
def skeletons(draw) -> Skeleton:
    n = draw(st.integers(1, 8))
    names = draw(st.lists(st.text(NAME_CHARS, min_size=1, max_size=12), min_size=n, max_size=n, unique=True))
    joints = []
    for i, name in enumerate(names):
        # parent: None (a new ROOT) or any earlier joint: depth-first order is
        # kept by writing children right after... so restrict to the chain of
        # the previous joint's ancestors (what a depth-first file can express).
        if i == 0:
            parent = None
        else:
            chain = [i - 1]
            while joints[chain[-1]].parent is not None:
                chain.append(joints[chain[-1]].parent)
            parent = draw(st.sampled_from(chain + [None]))
        channels = tuple(draw(st.permutations(CHANNELS))[: draw(st.integers(0, 6))])
        end_site = draw(st.none() | offsets)
        joints.append(Joint(name=name, parent=parent, offset=draw(offsets), channels=channels, end_site=end_site))
    if not any(j.channels for j in joints):
        first = joints[0]
        joints[0] = Joint(first.name, None, first.offset, ("Zrotation",), first.end_site)
    return Skeleton(tuple(joints))


@st.composite
def motions(draw) -> Motion:
    skeleton = draw(skeletons())
    channels = skeleton.channel_names()
    n_frames = draw(st.integers(1, 6))
    values = draw(st.lists(finite, min_size=len(channels) * n_frames, max_size=len(channels) * n_frames))
    data = np.array(values).reshape(len(channels), n_frames)
    frame_time = draw(st.floats(min_value=1e-4, max_value=10.0, allow_nan=False))
    return Motion(data, channels, frame_time, skeleton=skeleton)


SETTINGS = settings(max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(motions())
def test_bvh_round_trip_exact_and_at_precision(m):
    exact = parse_bvh(format_bvh(m, precision=None))
    assert exact.skeleton == m.skeleton
    assert exact.channels == m.channels
    assert exact.frame_time == m.frame_time  # never rounded
    np.testing.assert_array_equal(exact.data, m.data)
    six = parse_bvh(format_bvh(m))
    assert six.skeleton == m.skeleton
    # 6 decimals: at most half a unit of the 6th decimal, plus the float's own rounding
    np.testing.assert_allclose(six.data, m.data, rtol=1e-12, atol=5e-7 + 1e-9)


@SETTINGS
@given(motions())
def test_json_round_trip_exact(m):
    obj = json.loads(json.dumps(motion_to_json(m)))
    back = motion_from_json(obj)
    assert back.skeleton == m.skeleton and back.channels == m.channels
    assert back.frame_time == m.frame_time
    np.testing.assert_array_equal(back.data, m.data)
    # and BVH from the JSON form is the BVH of the original
    assert format_bvh(back) == format_bvh(m)
