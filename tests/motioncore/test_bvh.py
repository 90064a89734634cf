"""Reading BVH: one small fixture per bullet of issue 2's "Reading BVH"."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from motioncore import BVHWarning, Motion, format_bvh, parse_bvh, read_bvh, write_bvh

SMALL_VALUES = np.array(
    [
        [0.5, 90.25, -1.0, 10.0, -20.0, 30.0, 1.0, 2.0, 3.0],
        [0.6, 90.5, -1.5, 11.0, -21.0, 31.0, 1.5, 2.5, 3.5],
        [0.7, 90.75, -2.0, 12.0, -22.0, 32.0, 2.0, 3.0, 4.0],
    ]
).T


def _read(fixtures_dir, name: str) -> Motion:
    with warnings.catch_warnings():
        warnings.simplefilter("error", BVHWarning)  # no fixture but one should warn
        return read_bvh(fixtures_dir / name)


def test_per_joint_orders_and_rotations_before_positions(fixtures_dir):
    m = _read(fixtures_dir, "mixed_orders_rotations_first.bvh")
    sk = m.skeleton
    assert [j.name for j in sk.joints] == ["Hips", "Spine", "Leg"]
    assert sk.joints[0].channels == ("Yrotation", "Xrotation", "Zrotation", "Zposition", "Xposition", "Yposition")
    assert [j.rotation_order for j in sk.joints] == ["YXZ", "ZXY", "XZY"]
    assert m.channels[:4] == ("Hips.Yrotation", "Hips.Xrotation", "Hips.Zrotation", "Hips.Zposition")
    # columns are in file order: Hips.Zposition is the 4th number of each row
    np.testing.assert_array_equal(m.data[3], [10.0, 11.0, 12.0])
    np.testing.assert_array_equal(m.data[:, 2], [2.0, 3.0, 4.0, 12.0, 22.0, 32.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0])
    assert sk.joints[1].end_site == (0.0, 5.5, 0.25)
    assert m.frame_time == 0.0333333


def test_any_channel_count_and_leaf_without_end_site(fixtures_dir):
    m = _read(fixtures_dir, "channel_counts_leaf_without_end_site.bvh")
    sk = m.skeleton
    counts = {j.name: len(j.channels) for j in sk.joints}
    assert counts == {"pelvis": 3, "spine": 6, "neck": 0, "head": 1, "tail": 2}
    assert sk.joints[1].position_channels == ("Xposition", "Yposition", "Zposition")  # non-root positions
    head = sk.joints[sk.joint_index("head")]
    assert head.end_site is None and head.channels == ("Yrotation",)
    assert sk.joints[sk.joint_index("tail")].parent == 0
    assert m.data.shape == (12, 2)
    np.testing.assert_array_equal(m.data[:, 1], -np.arange(1, 13))
    assert m.channels[9] == "head.Yrotation"


def test_several_roots_and_end_site_capitalisation(fixtures_dir):
    m = _read(fixtures_dir, "two_roots_end_site_case.bvh")
    sk = m.skeleton
    assert sk.roots == (0, 2)
    assert sk.joints[1].end_site == (1.0, 0.0, 0.0)  # "END SITE"
    assert sk.joints[2].end_site == (0.0, 1.0, 0.0)  # "end site" on a ROOT
    assert sk.joints[2].offset == (5.0, 0.0, 0.0)
    np.testing.assert_array_equal(m.data[9:, 1], [6.0, 0.0, 0.0])


def test_frames_count_disagreeing_with_rows_warns_and_rows_win(fixtures_dir):
    with pytest.warns(BVHWarning, match=r"Frames: 5.*3 frames"):
        m = read_bvh(fixtures_dir / "frames_count_mismatch.bvh")
    assert m.n_frames == 3
    np.testing.assert_array_equal(m.data[0], [0, 1, 2])


def test_on_warning_receives_the_message_instead_of_warnings(fixtures_dir):
    seen: list[str] = []
    with warnings.catch_warnings():
        warnings.simplefilter("error", BVHWarning)  # nothing may reach the warnings module
        m = read_bvh(fixtures_dir / "frames_count_mismatch.bvh", on_warning=seen.append)
        parse_bvh((fixtures_dir / "frames_count_mismatch.bvh").read_bytes(), on_warning=seen.append)
    assert m.n_frames == 3
    assert len(seen) == 2 and all("Frames: 5" in w and "3 frames" in w for w in seen)


def test_huge_frames_header_does_not_allocate():
    text = (
        "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Xposition\n}\n"
        "MOTION\nFrames: 999999999999\nFrame Time: 0.1\n1\n2\n"
    )
    with pytest.warns(BVHWarning, match="999999999999"):
        m = parse_bvh(text)
    assert m.n_frames == 2 and m.data.nbytes == 16


@pytest.mark.parametrize("name", ["crlf_bom.bvh", "cr_only.bvh", "layout_split_frames_scientific.bvh"])
def test_line_endings_bom_tabs_layouts_and_scientific_notation(fixtures_dir, name):
    raw = (fixtures_dir / name).read_bytes()
    if name == "crlf_bom.bvh":
        assert raw.startswith(b"\xef\xbb\xbf") and b"\r\n" in raw
    if name == "cr_only.bvh":
        assert b"\r" in raw and b"\n" not in raw
    m = _read(fixtures_dir, name)
    assert m.channels[0] == "Hips.Xposition"
    assert m.skeleton.joints[1].end_site == (0.0, 4.0, 0.0)
    np.testing.assert_allclose(m.frame_time, 0.008333, rtol=0, atol=0)
    np.testing.assert_array_equal(m.data, SMALL_VALUES)


def test_parse_bvh_takes_bytes_and_str_alike(fixtures_dir):
    raw = (fixtures_dir / "crlf_bom.bvh").read_bytes()
    np.testing.assert_array_equal(parse_bvh(raw).data, parse_bvh(raw.decode("utf-8-sig")).data)


def test_punctuated_joint_names(fixtures_dir):
    m = _read(fixtures_dir, "punctuated_joint_names.bvh")
    assert [j.name for j in m.skeleton.joints] == ["mixamorig:Hips", "mixamorig:LeftUpLeg.001", "Bip01_L-Foot[1]"]
    assert m.channels[0] == "mixamorig:Hips.Xposition"
    assert "mixamorig:LeftUpLeg.001.Zrotation" in m.channels
    again = parse_bvh(format_bvh(m))
    assert again.skeleton == m.skeleton and again.channels == m.channels


def test_cmu_clip_exact_values(fixtures_dir):
    m = _read(fixtures_dir, "cmu_12_01_walk_40frames.bvh")
    assert m.data.shape == (96, 40)
    assert m.frame_time == 0.0083333
    assert (m.skeleton.n_joints, m.skeleton.n_end_sites) == (31, 7)  # as MANIFEST.tsv lists the source
    # the first number of the first row and the last of the last row, as written
    lines = (fixtures_dir / "cmu_12_01_walk_40frames.bvh").read_text().splitlines()
    first = [float(v) for v in lines[-40].split()]
    last = [float(v) for v in lines[-1].split()]
    np.testing.assert_array_equal(m.data[:, 0], first)
    np.testing.assert_array_equal(m.data[:, -1], last)
    assert m.source_precision == 4


def test_write_read_is_lossless_for_layout(tmp_path, fixtures_dir):
    for fixture in sorted(fixtures_dir.glob("*.bvh")):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", BVHWarning)
            m = read_bvh(fixture)
        out = tmp_path / fixture.name
        write_bvh(m, out)
        back = read_bvh(out)  # a written file never warns: Frames is right
        assert back.skeleton == m.skeleton, fixture.name
        assert back.channels == m.channels
        assert back.frame_time == m.frame_time
        np.testing.assert_allclose(back.data, m.data, rtol=1e-6, atol=5e-7)
        exact = parse_bvh(format_bvh(m, precision=None))
        np.testing.assert_array_equal(exact.data, m.data)


def test_precision_is_configurable_and_source_precision_is_kept(fixtures_dir):
    m = _read(fixtures_dir, "cmu_12_01_walk_40frames.bvh")
    text2 = format_bvh(m, precision=2)
    row = text2.splitlines()[-1].split()
    assert all(len(v.split(".")[1]) == 2 for v in row)
    np.testing.assert_allclose(parse_bvh(text2).data, m.data, atol=0.005 + 1e-12)
    source = format_bvh(m, precision="source")
    assert source.splitlines()[-1].split()[0].split(".")[1].__len__() == 4
    np.testing.assert_array_equal(parse_bvh(source).data, m.data)
    # a changed motion forgets the source precision
    assert m.with_data(m.data * 2).source_precision is None
    with pytest.raises(ValueError):
        format_bvh(m, precision=-1)
    with pytest.raises(ValueError):
        format_bvh(m, precision="many")


def test_no_negative_zero_text():
    m = parse_bvh(
        "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 2 Xposition Yposition\n}\n"
        "MOTION\nFrames: 1\nFrame Time: 0.1\n-0.0000001 -0.0\n"
    )
    assert format_bvh(m).splitlines()[-1] == "0.000000 0.000000"


def test_motion_without_skeleton_is_written_with_flat_roots():
    m = Motion.from_fps(np.arange(6.0).reshape(3, 2), ["A.Xposition", "A.Zrotation", "B:x.Yrotation"], fps=30)
    back = parse_bvh(format_bvh(m))
    assert back.channels == m.channels
    assert back.skeleton.roots == (0, 1)
    np.testing.assert_array_equal(back.data, m.data)
    with pytest.raises(ValueError, match="channel"):
        format_bvh(Motion.from_fps(np.zeros((1, 2)), ["nodot"], fps=30))


@pytest.mark.parametrize("precision", [0, 1, 3, 6, 9])
def test_vectorised_writer_matches_printf(precision):
    from motioncore.bvh import _format_fixed

    rng = np.random.default_rng(precision)
    values = rng.normal(size=(40, 9)) * 10.0 ** rng.integers(-7, 6, size=(40, 9))
    values[0, :6] = [0.0, -0.0, -1e-12, 1.0, -1.0, 10.0**5]
    printf = "".join(
        " ".join(f"%.{precision}f" % (v + 0.0) for v in np.round(row, precision)) + "\n" for row in values
    )
    # np.round(...) + 0.0 turns a rounded -0.0 into 0.0, as the writer does
    assert _format_fixed(values, precision) == printf


def test_huge_values_fall_back_to_printf():
    # |x| · 10^precision ≥ 2^53 at the largest value a motion may hold (1e9).
    m = Motion.from_fps(np.array([[1e9, -9.99e8, 3.0]]), ["A.Xposition"], fps=10)
    back = parse_bvh(format_bvh(m, precision=12))
    np.testing.assert_allclose(back.data, m.data, rtol=1e-15)


def _flat_text(names: list[str], rows: str, *, frame_time_line: str = "Frame Time: 0.1") -> str:
    joints = "".join(f"ROOT {n}\n{{\n\tOFFSET 0 0 0\n\tCHANNELS 1 Xposition\n}}\n" for n in names)
    return f"HIERARCHY\n{joints}MOTION\nFrames: 2\n{frame_time_line}\n{rows}"


def test_hierarchy_longer_than_the_decoded_prefix():
    # 3,000 joints (> 64 kB of header), names with multi-byte characters
    names = [f"jöint_{i}" for i in range(3000)]
    text = _flat_text(names, " ".join(["1"] * 3000) + "\n" + " ".join(["2"] * 3000) + "\n")
    assert len(text.encode()) > 1 << 16
    m = parse_bvh(text.encode())
    assert m.skeleton.n_joints == 3000 and m.skeleton.joints[-1].name == "jöint_2999"
    np.testing.assert_array_equal(m.data[:, 1], 2.0)


def test_latin1_names_are_read(tmp_path):
    raw = _flat_text(["Bíceps", "Mão"], "1 2\n3 4\n").encode("latin-1")
    path = tmp_path / "latin1.bvh"
    path.write_bytes(raw)
    m = read_bvh(path)
    assert m.channels == ("Bíceps.Xposition", "Mão.Xposition")
    out = tmp_path / "out.bvh"
    write_bvh(m, out)  # written back as UTF-8
    assert read_bvh(out).channels == m.channels


def test_values_on_the_frame_time_line_and_a_single_line_block():
    m = parse_bvh(_flat_text(["a", "b"], "3 4\n", frame_time_line="Frame Time: 0.1 1 2"))
    np.testing.assert_array_equal(m.data, [[1, 3], [2, 4]])
    m = parse_bvh(_flat_text(["a", "b"], "", frame_time_line="Frame Time: 0.1 1 2 3 4"))
    np.testing.assert_array_equal(m.data, [[1, 3], [2, 4]])


def test_skeleton_not_in_depth_first_order_is_written_consistently():
    from motioncore import Joint, Skeleton

    sk = Skeleton(
        (
            Joint("A", None, (0, 0, 0), ("Xposition",)),
            Joint("C", None, (1, 0, 0), ("Yposition",)),
            Joint("B", 0, (0, 1, 0), ("Zrotation",)),  # A's child listed after root C
        )
    )
    m = Motion(np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]]), sk.channel_names(), 0.1, skeleton=sk)
    back = parse_bvh(format_bvh(m))
    assert [j.name for j in back.skeleton.joints] == ["A", "B", "C"]
    for name in m.channels:
        np.testing.assert_array_equal(back.data[back.channel_index(name)], m.data[m.channel_index(name)])


def test_deep_chain_is_written_without_recursion():
    from motioncore import Joint, Skeleton

    joints = tuple(Joint(f"j{i}", None if i == 0 else i - 1, (0, 1, 0), ("Xrotation",)) for i in range(3000))
    sk = Skeleton(joints)
    m = Motion(np.zeros((3000, 1)), sk.channel_names(), 0.1, skeleton=sk)
    text = format_bvh(m)
    assert text.count("JOINT") == 2999 and text.count("{") == text.count("}")
