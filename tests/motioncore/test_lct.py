"""The Lapped Cosine Transform: perfect reconstruction, Princen–Bradley, compaction, errors."""

from __future__ import annotations

import numpy as np
import pytest

from motioncore import LappedCosineTransform, LCTImage, ilct, lct
from motioncore.errors import MotionValidationError, ParameterError

BLOCK_LENGTHS = [2, 3, 4, 7, 97, 128]


@pytest.mark.parametrize("window", ["sine", "kbd"])
@pytest.mark.parametrize("block_length", BLOCK_LENGTHS)
@pytest.mark.parametrize("n_frames", [1, 2, 5, 131, 512])
def test_perfect_reconstruction_batched(block_length: int, window: str, n_frames: int) -> None:
    rng = np.random.default_rng(block_length * 1000 + n_frames)
    x = rng.standard_normal((2, 3, n_frames)) * 10.0 + 3.0
    plan = LappedCosineTransform(block_length, window=window)
    coefficients = plan.forward(x)
    assert coefficients.shape == (2, 3, plan.n_blocks(n_frames), block_length)
    y = plan.inverse(coefficients, n_frames=n_frames)
    assert y.shape == x.shape
    # relative to the signal's scale, first and last frames included
    error = np.abs(y - x).max(axis=-1) / np.abs(x).max(axis=-1)
    assert error.max() < 1e-10
    assert np.abs(y[..., 0] - x[..., 0]).max() < 1e-10 * np.abs(x).max()
    assert np.abs(y[..., -1] - x[..., -1]).max() < 1e-10 * np.abs(x).max()


def _dense_block(plan: LappedCosineTransform, x: np.ndarray, j: int) -> np.ndarray:
    """Block j's coefficients straight from the local cosine basis (no fold, no DCT)."""
    n_len, m = plan.block_length, plan.half_overlap
    frames = np.arange(j * n_len - m, (j + 1) * n_len + m)
    t = frames - j * n_len + 0.5  # frames from the block's left border

    def bell(u: np.ndarray) -> np.ndarray:
        inside = np.abs(u) < m
        index = np.clip(np.round(u + m - 0.5).astype(int), 0, max(2 * m - 1, 0))
        return np.where(inside, plan.bell[index], (u >= m).astype(float))

    window = bell(t) * bell(n_len - t)
    k = np.arange(n_len)
    basis = np.sqrt(2.0 / n_len) * np.cos(np.pi / n_len * np.outer(k + 0.5, t))
    return basis @ (window * x[frames])


@pytest.mark.parametrize("window", ["sine", "kbd"])
@pytest.mark.parametrize("block_length", [2, 3, 8, 7, 16])
def test_interior_blocks_match_the_dense_local_cosine_basis(block_length: int, window: str) -> None:
    rng = np.random.default_rng(7)
    x = rng.standard_normal(block_length * 6)
    plan = LappedCosineTransform(block_length, window=window)
    coefficients = plan.forward(x)
    for j in range(1, 5):
        np.testing.assert_allclose(coefficients[j], _dense_block(plan, x, j), atol=1e-12)


@pytest.mark.parametrize("window", ["sine", "kbd"])
@pytest.mark.parametrize("block_length", [2, 3, 4, 7, 64, 97, 128])
def test_princen_bradley(block_length: int, window: str) -> None:
    plan = LappedCosineTransform(block_length, window=window)
    assert plan.princen_bradley_error() < 1e-12
    m = plan.half_overlap
    assert plan.bell.shape == (2 * m,)
    # a rising bell: increasing, in (0, 1)
    assert np.all(np.diff(plan.bell) > 0)
    assert plan.bell.min() > 0 and plan.bell.max() < 1


def test_kbd_differs_from_sine_and_alpha_matters() -> None:
    sine = LappedCosineTransform(64).bell
    kbd4 = LappedCosineTransform(64, window="kbd", kbd_alpha=4.0).bell
    kbd1 = LappedCosineTransform(64, window="kbd", kbd_alpha=1.0).bell
    assert np.abs(sine - kbd4).max() > 0.01
    assert np.abs(kbd4 - kbd1).max() > 0.01


@pytest.mark.parametrize("window", ["sine", "kbd"])
def test_orthonormal_energy(window: str) -> None:
    rng = np.random.default_rng(3)
    x = rng.standard_normal((4, 12 * 9))
    c = LappedCosineTransform(12, window=window).forward(x)
    np.testing.assert_allclose((c**2).sum(axis=(-2, -1)), (x**2).sum(axis=-1), rtol=1e-12)


@pytest.mark.parametrize("window", ["sine", "kbd"])
@pytest.mark.parametrize("bin_index", [0, 3, 10])
def test_cosine_at_a_bin_frequency_concentrates_in_that_bin(window: str, bin_index: int) -> None:
    fps = 120.0
    plan = LappedCosineTransform(32, window=window)
    frequency = plan.frequencies_hz(fps)[bin_index]
    t = np.arange(32 * 12) / fps
    x = np.cos(2 * np.pi * frequency * t + 0.7)
    c = plan.forward(x)
    energy = (c[2:-2] ** 2).sum(axis=0)  # interior blocks: away from the borders
    assert int(np.argmax(energy)) == bin_index
    assert energy[bin_index] / energy.sum() > 0.7


def test_frequencies_and_block_times() -> None:
    plan = LappedCosineTransform(10)
    np.testing.assert_allclose(plan.frequencies_hz(30.0), (np.arange(10) + 0.5) * 30.0 / 20.0)
    assert plan.n_blocks(25) == 3
    assert plan.pad_frames(25) == 5
    assert plan.n_blocks(30) == 3 and plan.pad_frames(30) == 0
    np.testing.assert_allclose(plan.block_times_s(25, 10.0), [0.45, 1.45, 2.45])


def test_inputs_are_not_modified() -> None:
    rng = np.random.default_rng(5)
    x = rng.standard_normal((3, 40))
    x_copy = x.copy()
    plan = LappedCosineTransform(8)
    c = plan.forward(x)
    c_copy = c.copy()
    plan.inverse(c, n_frames=40)
    np.testing.assert_array_equal(x, x_copy)
    np.testing.assert_array_equal(c, c_copy)
    # a multiple of the block length takes the no-padding path
    plan.forward(x[:, :32])
    np.testing.assert_array_equal(x, x_copy)


@pytest.mark.parametrize("block_length", [7, 16])
@pytest.mark.parametrize("n_interior_out", [0, 1, 3, 9])
def test_replicated_interior_blocks_extend_a_periodic_signal(
    block_length: int, n_interior_out: int
) -> None:
    """The documented border meaning: block 0, k interior copies, the last block."""
    rng = np.random.default_rng(block_length)
    one_cycle = rng.standard_normal(block_length)
    n_frames = block_length * 5 - 3  # the last block holds 3 mirrored frames
    x = np.tile(one_cycle, 6)[:n_frames]
    plan = LappedCosineTransform(block_length)
    c = plan.forward(x)
    interior = c[1:-1]
    np.testing.assert_allclose(interior, np.broadcast_to(interior[0], interior.shape), atol=1e-12)
    dilated = np.concatenate([c[:1]] + [c[1:2]] * n_interior_out + [c[-1:]], axis=0)
    n_out = (n_interior_out + 2) * block_length - plan.pad_frames(n_frames)
    y = plan.inverse(dilated, n_frames=n_out)
    expected = np.tile(one_cycle, n_interior_out + 3)[:n_out]
    np.testing.assert_allclose(y, expected, atol=1e-12)


def test_lct_image_round_trip_and_json() -> None:
    import json

    from motioncore import Motion

    rng = np.random.default_rng(9)
    data = rng.standard_normal((2, 50))
    motion = Motion.from_fps(data, ["Hips.Xposition", "Hips.Yrotation"], fps=30.0)
    image = lct(motion, block_length=12, window="kbd")
    assert isinstance(image, LCTImage)
    assert image.coefficients.shape == (2, 5, 12)
    assert image.channels == motion.channels
    assert image.fps == pytest.approx(30.0)
    np.testing.assert_allclose(ilct(image), data, atol=1e-12)
    payload = json.loads(json.dumps(image.to_dict()))
    assert payload["n_frames"] == 50 and payload["window"] == "kbd"
    assert np.array(payload["coefficients"]).shape == (2, 5, 12)
    assert len(payload["block_times_s"]) == 5 and len(payload["frequencies_hz"]) == 12
    one = lct(data[0], block_length=12, fps=30.0)
    assert one.coefficients.shape == (1, 5, 12)
    np.testing.assert_allclose(ilct(one)[0], data[0], atol=1e-12)
    np.testing.assert_allclose(ilct(one, n_frames=20)[0], data[0, :20], atol=1e-12)


@pytest.mark.parametrize("block_length", [1, 0, -4, 2.5, True, "8", None])
def test_bad_block_length(block_length: object) -> None:
    with pytest.raises(ParameterError, match="block_length"):
        LappedCosineTransform(block_length)  # type: ignore[arg-type]


def test_bad_window_and_alpha() -> None:
    with pytest.raises(ParameterError, match="window"):
        LappedCosineTransform(8, window="hann")
    for alpha in (0.0, -1.0, float("nan"), "x"):
        with pytest.raises(ParameterError, match="kbd_alpha"):
            LappedCosineTransform(8, window="kbd", kbd_alpha=alpha)  # type: ignore[arg-type]


def test_bad_signals_and_coefficients() -> None:
    plan = LappedCosineTransform(4)
    x = np.ones(10)
    x[3] = np.nan
    with pytest.raises(MotionValidationError, match="nan"):
        plan.forward(x)
    with pytest.raises(MotionValidationError):
        plan.forward(np.array([]))
    with pytest.raises(MotionValidationError):
        plan.forward(np.float64(1.0))
    c = plan.forward(np.ones(10))
    with pytest.raises(MotionValidationError, match="block_length=4"):
        plan.inverse(c[:, :3], n_frames=10)
    with pytest.raises(ParameterError, match="n_frames=13"):
        plan.inverse(c, n_frames=13)
    with pytest.raises(ParameterError, match="n_frames"):
        plan.inverse(c, n_frames=0)
    with pytest.raises(ParameterError, match="fps"):
        lct(np.ones((2, 10)), block_length=4)
    with pytest.raises(ParameterError, match="fps"):
        plan.frequencies_hz(-1.0)


def test_fast_block_length() -> None:
    from motioncore.lct import fast_block_length

    for n in (2, 3, 7, 96, 97, 101, 113, 127, 151):
        fast = fast_block_length(n)
        assert fast >= n and fast <= 1.1 * n + 1
        factors, rest = [], fast
        for p in (2, 3, 5, 7, 11):
            while rest % p == 0:
                rest //= p
                factors.append(p)
        assert rest == 1, (n, fast)
    assert fast_block_length(96) == 96
    with pytest.raises(ParameterError):
        fast_block_length(1)


@pytest.mark.parametrize("block_length", [4, 16, 64])
def test_even_bells_are_the_standard_mdct_windows(block_length: int) -> None:
    """For an even N the bell is the rising half of the usual 2N-point window."""
    import scipy.signal

    n = np.arange(block_length)
    sine = LappedCosineTransform(block_length).bell
    np.testing.assert_allclose(sine, np.sin(np.pi * (n + 0.5) / (2 * block_length)), atol=1e-15)
    kbd = LappedCosineTransform(block_length, window="kbd", kbd_alpha=4.0).bell
    reference = scipy.signal.windows.kaiser_bessel_derived(2 * block_length, beta=np.pi * 4.0)
    np.testing.assert_allclose(kbd, reference[:block_length], atol=1e-14)


def test_non_contiguous_inputs() -> None:
    rng = np.random.default_rng(12)
    x = rng.standard_normal((40, 3)).T  # (3, 40), Fortran-ordered
    plan = LappedCosineTransform(6, window="kbd")
    c = plan.forward(x)
    np.testing.assert_allclose(plan.forward(np.ascontiguousarray(x)), c, atol=1e-14)
    strided = np.moveaxis(np.stack([c, c], axis=-1), -1, 0)[1]  # a non-contiguous view
    assert not strided.flags.c_contiguous
    np.testing.assert_allclose(plan.inverse(strided, n_frames=40), x, atol=1e-12)
