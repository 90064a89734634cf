"""The Lapped Cosine Transform (paper §4.1): a time × frequency image of a motion.

The Malvar / Coifman–Meyer local cosine basis (the MLT): frames are cut into
blocks of ``N = block_length``; at each border the signal is folded with a
bell ``r`` (a 2 × 2 rotation of the ``M = N // 2`` frames on each side), then
each block goes through an orthonormal DCT-IV. Orthogonal, so the inverse
(DCT-IV, unfold) reconstructs exactly (TDAC).

Geometry: block ``j`` covers frames ``j·N … j·N + N − 1``; a border lies half
a frame before frame ``j·N``; ``r`` is sampled at ``±½, ±3⁄2, …, ±(M − ½)``
frames from it and satisfies Princen–Bradley, ``r(t)² + r(−t)² = 1``
(:meth:`LappedCosineTransform.princen_bradley_error`). An odd ``N`` leaves
each block's middle frame out of both folds. Windows: ``"sine"``,
``r(t) = sin(π/4 · (1 + t/M))``, and ``"kbd"`` (Kaiser–Bessel-derived,
``β = π·kbd_alpha``).

Borders of the clip: block 0 is not folded at its left border (an even
extension before frame 0); the clip is mirror-padded past its last frame to
``ceil(n_frames / N)`` blocks (:meth:`LappedCosineTransform.pad_frames`), and
the last block is not folded at its right border. Replicating interior blocks
only is the safe dilation (§5.1.2).

Arrays: ``x`` (..., n_frames), coefficients (..., n_blocks, block_length),
frequency last; inputs never modified. The basis functions, the border
reasoning and the speed of the DCT-IV: ``docs/lct.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.fft

from ._checks import motion_input, positive_number
from .errors import MotionValidationError, ParameterError

__all__ = ["LappedCosineTransform", "LCTImage", "lct", "ilct", "fast_block_length", "WINDOWS"]

WINDOWS = ("sine", "kbd")


def _check_block_length(block_length: object) -> int:
    if isinstance(block_length, bool) or not isinstance(block_length, (int, np.integer)):
        raise ParameterError(
            f"block_length must be an integer ≥ 2 frames, got {block_length!r}",
            parameter="block_length",
        )
    if block_length < 2:
        raise ParameterError(
            f"block_length must be ≥ 2 frames, got {block_length}", parameter="block_length"
        )
    return int(block_length)


def _check_fps(fps: object) -> float:
    return positive_number(fps, "fps")


def _check_n_frames(n_frames: object, *, name: str = "n_frames") -> int:
    if isinstance(n_frames, bool) or not isinstance(n_frames, (int, np.integer)):
        raise ParameterError(f"{name} must be an integer ≥ 1, got {n_frames!r}", parameter=name)
    if n_frames < 1:
        raise ParameterError(f"{name} must be ≥ 1, got {n_frames}", parameter=name)
    return int(n_frames)


def _as_signal(x: object, *, name: str, min_ndim: int) -> np.ndarray:
    try:
        array = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise MotionValidationError(f"{name} is not a numeric array: {exc}", field=name) from None
    if array.ndim < min_ndim:
        raise MotionValidationError(
            f"{name} must have at least {min_ndim} dimension(s), got shape {array.shape}",
            field=name,
        )
    if array.size == 0:
        raise MotionValidationError(f"{name} is empty: shape {array.shape}", field=name)
    if not np.isfinite(array).all():
        where = tuple(int(i) for i in np.argwhere(~np.isfinite(array))[0])
        raise MotionValidationError(
            f"{name} holds a non-finite value ({array[where]}) at index {where}", field=name
        )
    return array


def _bell(half_overlap: int, window: str, kbd_alpha: float) -> np.ndarray:
    """The rising bell ``r(t)`` at ``t = −(M − ½) … (M − ½)``, shape (2M,)."""
    m = half_overlap
    if window == "sine":
        t = np.arange(2 * m) - m + 0.5
        return np.sin(np.pi / 4.0 * (1.0 + t / m))
    # Kaiser–Bessel-derived: the cumulative energy of a Kaiser window of
    # 2M + 1 points; symmetry of the Kaiser window gives Princen–Bradley.
    kaiser = np.kaiser(2 * m + 1, np.pi * kbd_alpha)
    cumulative = np.cumsum(kaiser)
    return np.sqrt(cumulative[:-1] / cumulative[-1])


def fast_block_length(min_block_length: int) -> int:
    """The smallest block length ≥ ``min_block_length`` whose DCT-IV is fast.

    Every block length works, but scipy's DCT-IV of a length with a large
    prime factor (97, 101, 113, 127, 151…) runs its generic O(N²) pass: the
    LCT then costs 5–8 one-shot DCT-IVs over the same array instead of 2–2.6
    (measured on (96, 7200)). The 11-smooth lengths (``scipy.fft.next_fast_len``)
    are fast; a caller that warps the clip so a cycle spans a chosen number of
    samples can pick one of these at the price of a slightly larger warp.
    """
    n = _check_block_length(min_block_length)
    return int(scipy.fft.next_fast_len(n))


class LappedCosineTransform:
    """A lapped cosine transform plan for one block length and window.

    Parameters
    ----------
    block_length : int ≥ 2
        Frames per block (``N``); the hop is also ``N`` (critically sampled).
        For retiming it is one fundamental cycle of the motion.
    window : {"sine", "kbd"}
        The folding bell (see the module docstring); both satisfy
        Princen–Bradley.
    kbd_alpha : float > 0
        The Kaiser–Bessel-derived window's α (``β = π·α``); ignored for
        ``"sine"``. 4 is the usual value.

    The plan holds no data; :meth:`forward` and :meth:`inverse` can be called
    on any number of signals of any length, batched over leading axes.
    See the module docstring for the block geometry and the border handling.
    """

    def __init__(self, block_length: int, *, window: str = "sine", kbd_alpha: float = 4.0) -> None:
        self._n = _check_block_length(block_length)
        if window not in WINDOWS:
            raise ParameterError(
                f"window must be one of {WINDOWS}, got {window!r}", parameter="window"
            )
        alpha = positive_number(kbd_alpha, "kbd_alpha")
        self._window = window
        self._alpha = alpha
        self._m = self._n // 2
        bell = _bell(self._m, window, alpha)
        bell.setflags(write=False)
        self._bell = bell
        # r(t) and r(−t) for t = ½ … M − ½: the two weights of each fold pair.
        self._r_pos = bell[self._m :].copy()
        self._r_neg = bell[: self._m][::-1].copy()

    # -- description -------------------------------------------------------
    @property
    def block_length(self) -> int:
        """Frames per block (``N``), also the hop and the number of frequency bins."""
        return self._n

    @property
    def window(self) -> str:
        return self._window

    @property
    def kbd_alpha(self) -> float:
        return self._alpha

    @property
    def half_overlap(self) -> int:
        """``M = N // 2``: frames on each side of a border that a fold mixes."""
        return self._m

    @property
    def bell(self) -> np.ndarray:
        """The rising bell ``r(t)``, shape (2M,), at ``t = −(M − ½) … (M − ½)`` frames."""
        return self._bell

    def __repr__(self) -> str:
        extra = f", kbd_alpha={self._alpha}" if self._window == "kbd" else ""
        return f"LappedCosineTransform({self._n}, window={self._window!r}{extra})"

    def princen_bradley_error(self) -> float:
        """``max |r(t)² + r(−t)² − 1|`` over the bell: 0 (to rounding) means invertible."""
        return float(np.max(np.abs(self._r_pos**2 + self._r_neg**2 - 1.0))) if self._m else 0.0

    def n_blocks(self, n_frames: int) -> int:
        """Blocks for a clip of ``n_frames`` frames: ``ceil(n_frames / N)``."""
        n_frames = _check_n_frames(n_frames)
        return -(-n_frames // self._n)

    def pad_frames(self, n_frames: int) -> int:
        """Mirror-padded frames at the end: ``n_blocks(n_frames)·N − n_frames``."""
        return self.n_blocks(n_frames) * self._n - n_frames

    def block_times_s(self, n_frames: int, fps: float) -> np.ndarray:
        """Centre time of each block in seconds, shape (n_blocks,).

        Frame ``i`` is at ``i / fps``; block ``j`` covers frames ``j·N … j·N + N − 1``,
        so its centre is ``(j·N + (N − 1)/2) / fps``.
        """
        fps = _check_fps(fps)
        j = np.arange(self.n_blocks(n_frames))
        return (j * self._n + (self._n - 1) / 2.0) / fps

    def frequencies_hz(self, fps: float) -> np.ndarray:
        """The DCT-IV bin centres ``(k + ½)·fps / (2N)`` in Hz, shape (N,)."""
        fps = _check_fps(fps)
        return (np.arange(self._n) + 0.5) * fps / (2.0 * self._n)

    # -- transform ---------------------------------------------------------
    def _fold(self, blocks: np.ndarray, *, inverse: bool) -> None:
        """Fold (or unfold) every interior border of ``blocks`` (..., n_blocks, N) in place.

        At a border, with ``R`` the M frames after it and ``L`` the M frames
        before it (nearest first), the fold is the rotation
        ``R ← r(t)·R + r(−t)·L``, ``L ← r(t)·L − r(−t)·R``; the unfold is its
        transpose. Written with in-place products into two buffers: new large
        arrays cost page faults, the arithmetic does not.
        """
        n, m = self._n, self._m
        r_pos, r_neg = self._r_pos, self._r_neg
        if inverse:
            r_neg = -r_neg  # the transpose of the rotation
        n_blocks = blocks.shape[-2]
        if not blocks.flags.c_contiguous:  # reshape would fold a copy
            raise AssertionError("_fold needs a C-contiguous array")
        rows = blocks.reshape(-1, n_blocks, n)
        # Signals in chunks of about 2**17 folded values: the two buffers stay
        # small (memory) and in cache (speed).
        chunk = max(1, (1 << 17) // max(1, (n_blocks - 1) * m))
        saved = np.empty((min(chunk, rows.shape[0]), n_blocks - 1, m))
        buffer = np.empty_like(saved)
        for start in range(0, rows.shape[0], chunk):
            part = rows[start : start + chunk]
            k = part.shape[0]
            right = part[:, 1:, :m]
            left = part[:, :-1, n - m :][..., ::-1]
            saved_right, buf = saved[:k], buffer[:k]
            np.copyto(saved_right, right)
            np.multiply(right, r_pos, out=right)
            np.multiply(left, r_neg, out=buf)
            right += buf
            np.multiply(left, r_pos, out=left)
            np.multiply(saved_right, r_neg, out=buf)
            left -= buf

    def forward(self, x: object) -> np.ndarray:
        """Coefficients of ``x``.

        Parameters
        ----------
        x : array_like [shape=(..., n_frames)], finite, n_frames ≥ 1

        Returns
        -------
        coefficients : np.ndarray [shape=(..., n_blocks, block_length)], float64
            ``coefficients[..., j, k]`` is block ``j``'s weight on the local
            cosine of frequency ``frequencies_hz(fps)[k]``. The transform is
            orthonormal: the coefficients' energy equals that of the
            (mirror-padded) signal.
        """
        signal = _as_signal(x, name="x", min_ndim=1)
        n_frames = signal.shape[-1]
        n, m = self._n, self._m
        n_blocks = -(-n_frames // n)
        pad = n_blocks * n - n_frames
        if pad > n_frames - 1:
            # A clip shorter than its padding: numpy repeats the reflection.
            widths = [(0, 0)] * (signal.ndim - 1) + [(0, pad)]
            padded = np.pad(signal, widths, mode="symmetric")
        else:
            # One fresh array, filled in place (never touch the caller's array).
            padded = np.empty(signal.shape[:-1] + (n_blocks * n,))
            padded[..., :n_frames] = signal
            if pad:
                padded[..., n_frames:] = signal[..., : n_frames - pad - 1 : -1]
        blocks = padded.reshape(signal.shape[:-1] + (n_blocks, n))
        if n_blocks > 1 and m:
            self._fold(blocks, inverse=False)
        return scipy.fft.dct(blocks, type=4, norm="ortho", axis=-1, overwrite_x=True)

    def inverse(self, coefficients: object, *, n_frames: int) -> np.ndarray:
        """The signal whose coefficients these are, its first ``n_frames`` frames.

        Parameters
        ----------
        coefficients : array_like [shape=(..., n_blocks, block_length)], finite
            Any number of blocks ≥ 1 (a dilated image is fine; see the module
            docstring for what replicated blocks mean at the borders).
        n_frames : int, 1 ≤ n_frames ≤ n_blocks·block_length
            Frames to return; the rest of the last block (mirror padding for an
            image made by :meth:`forward`) is dropped.

        Returns
        -------
        x : np.ndarray [shape=(..., n_frames)], float64
        """
        coeffs = _as_signal(coefficients, name="coefficients", min_ndim=2)
        n, m = self._n, self._m
        if coeffs.shape[-1] != n:
            raise MotionValidationError(
                f"coefficients must have block_length={n} bins on the last axis, "
                f"got shape {coeffs.shape}",
                field="coefficients",
            )
        n_blocks = coeffs.shape[-2]
        n_frames = _check_n_frames(n_frames)
        if n_frames > n_blocks * n:
            raise ParameterError(
                f"n_frames={n_frames} is more than {n_blocks} blocks of {n} frames can hold "
                f"({n_blocks * n})",
                parameter="n_frames",
            )
        # idct allocates a new array: the caller's coefficients stay untouched.
        blocks = np.ascontiguousarray(scipy.fft.idct(coeffs, type=4, norm="ortho", axis=-1))
        if n_blocks > 1 and m:
            self._fold(blocks, inverse=True)
        signal = blocks.reshape(coeffs.shape[:-2] + (n_blocks * n,))
        if n_frames == n_blocks * n:
            return signal
        return np.ascontiguousarray(signal[..., :n_frames])


@dataclass(frozen=True, eq=False)
class LCTImage:
    """The time × frequency image of a motion (paper Fig. 4), ready to return.

    Attributes
    ----------
    coefficients : np.ndarray [shape=(n_channels, n_blocks, n_freq)]
        ``n_freq == block_length``; see :class:`LappedCosineTransform`.
    block_times_s : np.ndarray [shape=(n_blocks,)], block centres in seconds
    frequencies_hz : np.ndarray [shape=(n_freq,)], DCT-IV bin centres in Hz
    block_length : int, frames per block
    n_frames : int, frames of the signal the image inverts to
    fps : float, frames per second
    window : str, ``"sine"`` or ``"kbd"``
    kbd_alpha : float, the KBD window's α (unused for ``"sine"``)
    channels : tuple of str or None, one name per coefficient row
    """

    coefficients: np.ndarray
    block_times_s: np.ndarray
    frequencies_hz: np.ndarray
    block_length: int
    n_frames: int
    fps: float
    window: str = "sine"
    kbd_alpha: float = 4.0
    channels: tuple[str, ...] | None = None

    @property
    def n_blocks(self) -> int:
        return int(self.coefficients.shape[-2])

    def transform(self) -> LappedCosineTransform:
        """The plan this image was (or can be) inverted with."""
        return LappedCosineTransform(self.block_length, window=self.window, kbd_alpha=self.kbd_alpha)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able python: lists of floats, ints and strings."""
        return {
            "block_length": int(self.block_length),
            "n_frames": int(self.n_frames),
            "n_blocks": self.n_blocks,
            "fps": float(self.fps),
            "window": self.window,
            "kbd_alpha": float(self.kbd_alpha),
            "channels": list(self.channels) if self.channels is not None else None,
            "block_times_s": [float(v) for v in self.block_times_s],
            "frequencies_hz": [float(v) for v in self.frequencies_hz],
            "coefficients": np.asarray(self.coefficients, dtype=float).tolist(),
        }


def lct(
    data: object,
    *,
    block_length: int,
    fps: float | None = None,
    window: str = "sine",
    kbd_alpha: float = 4.0,
) -> LCTImage:
    """The LCT image of a motion (paper §4.1).

    Parameters
    ----------
    data : Motion, or array_like [shape=(n_channels, n_frames)] or [shape=(n_frames,)]
        A 1-D array is one channel. For a :class:`~motioncore.Motion`, ``fps``
        and the channel names come from it.
    block_length : int ≥ 2, frames per block
    fps : float > 0, frames per second (required for an array; for a Motion,
        its own rate or None: a contradicting fps is a ``ParameterError``)
    window, kbd_alpha : see :class:`LappedCosineTransform`

    Returns
    -------
    LCTImage with ``coefficients`` of shape (n_channels, n_blocks, block_length).
    """
    array, fps, channels = motion_input(data, fps)
    plan = LappedCosineTransform(block_length, window=window, kbd_alpha=kbd_alpha)
    n_frames = array.shape[-1]
    coefficients = plan.forward(array)
    coefficients.setflags(write=False)
    return LCTImage(
        coefficients=coefficients,
        block_times_s=plan.block_times_s(n_frames, fps),
        frequencies_hz=plan.frequencies_hz(fps),
        block_length=plan.block_length,
        n_frames=n_frames,
        fps=fps,
        window=plan.window,
        kbd_alpha=plan.kbd_alpha,
        channels=channels,
    )


def ilct(image: LCTImage, *, n_frames: int | None = None) -> np.ndarray:
    """Invert an :class:`LCTImage`: shape (n_channels, n_frames).

    ``n_frames`` defaults to ``image.n_frames``; an image whose time axis was
    dilated (blocks replicated or dropped) may ask for any count up to
    ``image.n_blocks · image.block_length``.
    """
    if not isinstance(image, LCTImage):
        raise ParameterError(f"ilct needs an LCTImage, got {type(image).__name__}", parameter="image")
    return image.transform().inverse(
        image.coefficients, n_frames=image.n_frames if n_frames is None else n_frames
    )
