"""The fundamental ridge f0(t) (paper §4.2; notes in docs/notes/harmonics.md).

A coarse period from a windowed autocorrelation (paper §5.1.2), then a
harmonic-sum salience Σ_k |S(t, k·f)|² on a time × frequency picture
(``"stft"``: windowed Fourier; ``"gabor"``: Morlet wavelets), and the ridge
through it by dynamic programming. Frames and Hz throughout; x (C, N).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import fft as sp_fft
from scipy import ndimage
from scipy import signal as sp_signal

# Motion lives between 0.3 and 10 Hz (walks ~1 Hz, tremor up to ~10 Hz).
_F0_MIN_HZ = 0.3
_F0_MAX_HZ = 10.0
# Ridge search band around the coarse estimate: wide enough for a chirp of
# ±30 %, narrow enough to exclude the octaves (0.5·f0 and 2·f0).
_BAND_LO, _BAND_HI = 0.62, 1.6
_N_SALIENCE_HARMONICS = 3
# The paced ridge's salience is weighted by f to this power (:func:`_paced_fundamental_track`).
_PACED_POWER = 2


# --------------------------------------------------------------------------
# coarse period
# --------------------------------------------------------------------------
def _detrend_linear(x: np.ndarray) -> np.ndarray:
    n = x.shape[-1]
    t = np.arange(n) - (n - 1) / 2.0
    slope = (x @ t) / max(float(t @ t), 1e-300)
    return x - x.mean(axis=-1, keepdims=True) - slope[..., None] * t


def _normalize_rows(x: np.ndarray) -> np.ndarray:
    std = x.std(axis=-1, keepdims=True)
    return x / np.where(std > 1e-12, std, 1.0)


def _local_period_frames(x: np.ndarray, fps: float) -> float:
    """Fundamental period (frames) of the rows of ``x`` taken together.

    The paper's window computation (§5.1.2): a windowed circular
    autocorrelation, summed over the rows; the period is the lag of its
    dominant maximum, preferring a sub-multiple that is nearly as high (so the
    fundamental, not a multiple of it, is picked). Parabolic interpolation.
    """
    n = x.shape[-1]
    y = _normalize_rows(_detrend_linear(x)) * np.hanning(n)
    nfft = sp_fft.next_fast_len(2 * n)
    spec = sp_fft.rfft(y, nfft, axis=-1)
    ac = sp_fft.irfft((spec * spec.conj()).real.sum(axis=0), nfft)[:n]
    # Undo the triangular bias of the finite window so the maxima at
    # multiples of the period are comparable.
    w = np.hanning(n)
    wac = sp_fft.irfft(np.abs(sp_fft.rfft(w, nfft)) ** 2, nfft)[:n]
    ac = ac / np.maximum(wac, wac[0] * 1e-3)
    lo = max(2, int(math.floor(fps / _F0_MAX_HZ)))
    hi = min(int(math.ceil(fps / _F0_MIN_HZ)), int(0.75 * n))
    if hi <= lo + 2:
        return float(max(lo, n / 2))
    seg = ac[lo:hi]
    peaks, _ = sp_signal.find_peaks(seg)
    if peaks.size == 0:
        return float(lo + int(np.argmax(seg)))
    best = peaks[np.argmax(seg[peaks])]
    for div in (3, 2):
        target = (best + lo) / div - lo
        near = peaks[np.abs(peaks - target) <= max(2.0, 0.08 * (best + lo) / div)]
        if near.size and seg[near].max() >= 0.85 * seg[best]:
            best = near[np.argmax(seg[near])]
            break
    i = best + lo
    if 1 <= i < n - 1:
        y0, y1, y2 = ac[i - 1], ac[i], ac[i + 1]
        den = y0 - 2 * y1 + y2
        if den < 0:
            return float(i + 0.5 * (y0 - y2) / den)
    return float(i)


# --------------------------------------------------------------------------
# time × frequency analyses and the fundamental ridge
# --------------------------------------------------------------------------
def _analysis_signals(x: np.ndarray, period: float | None = None) -> np.ndarray:
    """At most 3 rows carrying the group's oscillation (normalised, detrended).

    The summed power of all channels equals that of all their principal
    components; the first three carry nearly all of it. With ``period``
    (frames, the coarse estimate) each row first loses its slow part, a
    Gaussian smoothing of std half a period (it passes 0.01 of the
    fundamental, 0.15 of the band's lowest candidate), for the ridge: otherwise
    a clip whose posture or turning drifts over many cycles (the PFNN
    captures) has its principal components taken by the drift, and the ridge
    sits at the band's low edge (NewCaptures10: 14.2 cycles by the phase where
    its stride marks count 19; 16.2 with the slow part removed).
    """
    if period is not None and x.shape[-1] > 2:
        x = x - ndimage.gaussian_filter1d(x, 0.5 * period, axis=-1, mode="reflect")
    y = _normalize_rows(_detrend_linear(x))
    if y.shape[0] <= 3:
        return y
    # Principal components through the small (C, C) covariance, not an SVD of
    # the (C, N) data: the same top components at a fraction of the cost.
    evals, evecs = np.linalg.eigh(y @ y.T)
    return evecs[:, -3:].T @ y


def _window_sigma_frames(period_frames: float, n_frames: int) -> float:
    # ~0.75 cycle std (≈ 4.5 cycles of support at ±3σ would exceed short clips):
    # keep the window inside the clip so a few-cycle clip still has a centre.
    return float(min(0.75 * period_frames, n_frames / 6.0))


def _salience_grid(f_c: float, fps: float) -> np.ndarray:
    ratios = np.exp(np.linspace(math.log(_BAND_LO), math.log(_BAND_HI), 49))
    return f_c * ratios


def _stft_salience(
    y: np.ndarray, fps: float, period: float, hop: int, n_steps: int, cand: np.ndarray
) -> np.ndarray:
    """Harmonic-sum power (n_cand, n_steps) on the windowed Fourier transform."""
    n = y.shape[-1]
    sigma = _window_sigma_frames(period, n)
    half = int(math.ceil(3 * sigma))
    win = sp_signal.windows.gaussian(2 * half + 1, sigma)
    mfft = int(2 ** math.ceil(math.log2(max(2 * half + 1, 16 * period))))
    # The slices of scipy.signal.ShortTimeFFT(win, hop, mfft).stft(y, p0=0,
    # p1=n_steps) (slice p centred at frame p·hop, zero outside the clip),
    # all in one batched FFT: ShortTimeFFT transforms slice by slice in a
    # Python loop, which with one fundamental per channel was a third of the
    # decomposition. Only |S|² is used, so its phase convention (the window
    # rolled to its centre) does not matter.
    width = 2 * half + 1
    padded = np.pad(y, ((0, 0), (half, half + hop)))
    slices = np.lib.stride_tricks.sliding_window_view(padded, width, axis=-1)[:, : (n_steps - 1) * hop + 1 : hop]
    spec = sp_fft.rfft(slices * win, n=mfft, axis=-1)  # (S, T, F)
    power = np.einsum("stf,stf->ft", spec.real, spec.real) + np.einsum("stf,stf->ft", spec.imag, spec.imag)
    df = fps / mfft
    sal = np.zeros((cand.size, n_steps))
    for k in range(1, _N_SALIENCE_HARMONICS + 1):
        fk = k * cand
        ok = fk < 0.5 * fps
        pos = fk[ok] / df
        i0 = np.floor(pos).astype(int)
        frac = (pos - i0)[:, None]
        i1 = np.minimum(i0 + 1, power.shape[0] - 1)
        sal[ok] += (1 - frac) * power[i0] + frac * power[i1]
    return sal


def _gabor_salience(
    y: np.ndarray, fps: float, period: float, hop: int, n_steps: int, cand: np.ndarray
) -> np.ndarray:
    """Harmonic-sum power (n_cand, n_steps) on a Gabor (Morlet) wavelet transform.

    Analytic Morlet wavelets, defined in the frequency domain as Gaussians of
    constant relative bandwidth (constant Q): at frequency f the time std is
    ``q/f`` seconds with ``q`` cycles (0.75, less for very short clips). The
    transform is evaluated only every ``hop`` frames by folding the spectrum
    (exact aliasing identity of the DFT), which keeps it cheap.
    """
    n = y.shape[-1]
    q = _window_sigma_frames(period, n) / period  # cycles
    sigma_max = q * fps / (cand[0])  # frames, at the lowest frequency
    m = int(math.ceil((n + 6 * sigma_max) / hop))
    m = sp_fft.next_fast_len(max(m, n_steps))
    nfft = m * hop
    spec = sp_fft.fft(y, nfft, axis=-1)  # (S, nfft)
    nu = sp_fft.fftfreq(nfft, d=1.0 / fps)
    sal = np.zeros((cand.size, n_steps))
    for k in range(1, _N_SALIENCE_HARMONICS + 1):
        fk = k * cand
        ok = np.nonzero(fk < 0.5 * fps)[0]
        for j in ok:
            f = fk[j]
            sig_f = f / (2 * math.pi * q)
            band = np.nonzero((nu > 0) & (np.abs(nu - f) < 5 * sig_f))[0]
            psi = np.exp(-0.5 * ((nu[band] - f) / sig_f) ** 2)
            folded = np.zeros((y.shape[0], m), dtype=np.complex128)
            np.add.at(folded, (slice(None), band % m), spec[:, band] * psi)
            w = sp_fft.ifft(folded, axis=-1)[:, :n_steps]
            sal[j] += (np.abs(w) ** 2).sum(axis=0)
    return sal


def _ridge(sal: np.ndarray, penalty: float) -> np.ndarray:
    """Fractional index (n_steps,) of the best continuous ridge through ``sal``.

    Dynamic programming over time: cost = −log(normalised salience) + penalty ·
    (Δ index)², jumps limited to ±3 candidate bins per step; then a parabolic
    refinement of the log-salience around the ridge.
    """
    n_c, n_t = sal.shape
    e = sal / max(float(sal.sum()), 1e-300)
    cost = -np.log(e + 1e-12)
    max_jump = 3
    shifts = np.arange(-max_jump, max_jump + 1)
    back = np.zeros((n_c, n_t), dtype=np.int64)
    idx = np.arange(n_c)
    # src[i, s] = i − shift_s: the predecessor bins, as indices into acc
    # padded with +inf on both sides (so out-of-range moves never win).
    src = idx[:, None] - shifts[None, :]
    src_pad = src + max_jump
    jump_cost = penalty * shifts.astype(np.float64) ** 2
    acc_pad = np.full(n_c + 2 * max_jump, np.inf)
    acc_pad[max_jump : max_jump + n_c] = cost[:, 0]
    rows = np.arange(n_c)
    for t in range(1, n_t):
        cand = acc_pad[src_pad] + jump_cost  # (n_c, 2·max_jump+1)
        best = np.argmin(cand, axis=1)
        back[:, t] = src[rows, best]
        acc_pad[max_jump : max_jump + n_c] = cand[rows, best] + cost[:, t]
    acc = acc_pad[max_jump : max_jump + n_c]
    path = np.zeros(n_t, dtype=np.int64)
    path[-1] = int(np.argmin(acc))
    for t in range(n_t - 1, 0, -1):
        path[t - 1] = back[path[t], t]
    frac = path.astype(np.float64)
    inner = (path > 0) & (path < n_c - 1)
    tt = np.nonzero(inner)[0]
    if tt.size:
        ls = np.log(sal[:, tt] + 1e-300)
        y0 = ls[path[tt] - 1, np.arange(tt.size)]
        y1 = ls[path[tt], np.arange(tt.size)]
        y2 = ls[path[tt] + 1, np.arange(tt.size)]
        den = y0 - 2 * y1 + y2
        ok = den < 0
        off = np.where(ok, 0.5 * (y0 - y2) / np.where(ok, den, -1.0), 0.0)
        frac[tt] += np.clip(off, -0.5, 0.5)
    return frac


def _fundamental_track(
    y: np.ndarray, fps: float, period: float, method: str, centre: np.ndarray | None = None
) -> np.ndarray:
    """f0(t) in Hz at every frame (N,) along the fundamental ridge.

    ``centre`` [shape=(N,)]: a local coarse period (frames) for a clip whose
    pace changes beyond the band around ``period``
    (:func:`_paced_fundamental_track`); None: the band around ``period``."""
    if centre is not None:
        return _paced_fundamental_track(y, fps, centre)
    n = y.shape[-1]
    hop = max(1, int(round(period / 4)))  # a quarter cycle per ridge step
    n_steps = int(math.ceil((n - 1) / hop)) + 1
    f_c = fps / period
    cand = _salience_grid(f_c, fps)
    if method == "stft":
        sal = _stft_salience(y, fps, period, hop, n_steps, cand)
    else:
        sal = _gabor_salience(y, fps, period, hop, n_steps, cand)
    # Penalty per candidate bin² and step, relative to the curvature of the
    # log-power peak (a Gaussian of std sigma_bins): the ridge may drift a bin
    # per step at little cost, and cannot hop to another component, which
    # would take many penalised steps across a valley of low salience.
    sigma_t = _window_sigma_frames(period, n)
    sigma_f = fps / (2 * math.pi * sigma_t)  # Hz, at f_c (both analyses)
    bin_hz = f_c * (math.log(_BAND_HI) - math.log(_BAND_LO)) / (cand.size - 1)
    sigma_bins = sigma_f / bin_hz
    frac = _ridge(sal, penalty=0.25 / sigma_bins**2)
    return _track_on_frames(np.interp(frac, np.arange(cand.size), np.log(cand)), hop, n)


def _track_on_frames(log_f: np.ndarray, hop: int, n: int) -> np.ndarray:
    """The ridge's log frequency per step (one every ``hop`` frames), smoothed,
    in Hz on every frame (n,). A ripple of the ridge at the cycle rate would
    become a phase modulation the envelopes cannot follow: the track is
    smoothed over a cycle (4 steps), twice, with local lines (Savitzky–Golay,
    order 1) so the ends and a chirp's slope are kept."""
    width = 5
    if log_f.size > width:
        for _ in range(2):
            log_f = sp_signal.savgol_filter(log_f, width, 1, mode="interp")
    return np.exp(np.interp(np.arange(n), np.arange(log_f.size) * hop, log_f))


def _paced_fundamental_track(y: np.ndarray, fps: float, centre: np.ndarray) -> np.ndarray:
    """f0(t) in Hz (N,) along the ridge of a clip whose pace changes: the band
    (:data:`_BAND_LO`…:data:`_BAND_HI`) moves with a local coarse period
    ``centre`` [shape=(N,), frames], on one log-frequency grid spanning all of
    them. A band around one whole-clip period cannot hold a jog → run → walk
    (PFNN Flat09: strides of 69–222 frames, whole-clip period 231, band
    144–373): there the ridge reads the run's fundamental as the third partial
    of a third of it, and counts 6.8 cycles where the clip has 16 strides. The
    picture is the Gabor one (constant Q: the same cycles of support at every
    pace; a Fourier window of one width holds two strides of a walk or six of
    a run), whichever ``method`` was asked: the decomposition records
    ``"gabor"``."""
    n = y.shape[-1]
    short = float(centre.min())
    typical = float(np.exp(np.mean(np.log(centre))))
    hop = max(1, int(round(short / 4)))
    n_steps = int(math.ceil((n - 1) / hop)) + 1
    t_steps = np.minimum(np.arange(n_steps) * hop, n - 1)
    f_c = fps / centre[t_steps]  # (n_steps,) the band's centre at each step
    d_log = (math.log(_BAND_HI) - math.log(_BAND_LO)) / 48  # the default grid's bin
    lo, hi = math.log(_BAND_LO * fps / float(centre.max())), math.log(_BAND_HI * fps / short)
    cand = np.exp(np.linspace(lo, hi, int(math.ceil((hi - lo) / d_log)) + 1))
    # Weighted by f² (the salience of the rows' velocities): a drift of posture
    # or turning over a few strides falls off as 1/f² there, and the stride
    # stands out of it (Flat09 by the clock: 13.2 cycles unweighted, 16.2).
    sal = _gabor_salience(y, fps, typical, hop, n_steps, cand) * (cand / cand.mean())[:, None] ** _PACED_POWER
    inside = (cand[:, None] >= _BAND_LO * f_c[None, :]) & (cand[:, None] <= _BAND_HI * f_c[None, :])
    sal = np.where(inside, sal, 0.0)
    q = _window_sigma_frames(typical, n) / typical  # cycles of the wavelets' std
    sigma_bins = 1.0 / (2 * math.pi * q * d_log)
    frac = _ridge(sal, penalty=0.25 / sigma_bins**2)
    return _track_on_frames(np.interp(frac, np.arange(cand.size), np.log(cand)), hop, n)
