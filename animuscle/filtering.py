"""Zero-lag low-pass and high-pass filtering of marker trajectories, force and EMG signals.

Convention: ``order`` is the order of the *whole* zero-lag filter. A Butterworth
design of order ``order / 2`` is run forwards and backwards
(``scipy.signal.butter`` + ``scipy.signal.filtfilt``), so the default ``order=4``
is the "fourth-order zero-lag Butterworth" of the biomechanics literature: a
second-order design applied twice.

Each pass attenuates the signal at the design cut-off by 3 dB, so two passes
would attenuate it by 6 dB and move the -3 dB point below the requested
frequency. We apply Winter's correction (Winter, *Biomechanics and Motor Control
of Human Movement*, 4th ed., section 3.4.4.3): the design cut-off is raised so
that the double-pass filter is at -3 dB (|H| = 1/√2) exactly at ``cutoff``.
For a design of order n = order / 2 run twice, with the bilinear transform's
pre-warping,

    C = (√2 − 1)^(1 / (2n)),   ω = tan(π · cutoff / rate) / C,
    design cut-off = rate / π · arctan(ω)

(C = 0.802 for n = 2: a 6 Hz zero-lag filter at 100 Hz uses a 7.43 Hz design).
A high-pass pass has |H|² = 1 / (1 + (ω_c / ω)^(2n)), so its design cut-off is
lowered instead: ω = tan(π · cutoff / rate) · C.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from .errors import GapError, ModelError

__all__ = ["design_cutoff", "highpass", "lowpass"]


def design_cutoff(cutoff: float, rate: float, order: int = 4) -> float:
    """Cut-off (Hz) of the single-pass design that puts the zero-lag filter's -3 dB at ``cutoff``.

    Parameters
    ----------
    cutoff : float
        Wanted -3 dB frequency of the forward-backward filter, Hz.
    rate : float
        Sampling rate, Hz.
    order : int
        Overall (even) order of the zero-lag filter; the design has order ``order // 2``.
    """
    n = order // 2
    c = (math.sqrt(2.0) - 1.0) ** (1.0 / (2.0 * n))
    return rate / math.pi * math.atan(math.tan(math.pi * cutoff / rate) / c)


def _highpass_design_cutoff(cutoff: float, rate: float, order: int) -> float:
    """:func:`design_cutoff` for a high-pass: lowered so that the zero-lag filter is at -3 dB."""
    n = order // 2
    c = (math.sqrt(2.0) - 1.0) ** (1.0 / (2.0 * n))
    return rate / math.pi * math.atan(math.tan(math.pi * cutoff / rate) * c)


def lowpass(x, rate: float, cutoff: float = 6.0, order: int = 4, axis: int = 0) -> np.ndarray:
    """Zero-lag Butterworth low-pass filter.

    Parameters
    ----------
    x : array_like, (..., n_samples, ...) float
        Signal, sampled along ``axis`` (time-major arrays: ``axis=0``). Any units;
        the result has the same units and shape.
    rate : float
        Sampling rate, Hz.
    cutoff : float
        -3 dB frequency of the whole (forward-backward) filter, Hz; 6 Hz by default.
        Winter's correction is applied (see the module docstring), so the design
        cut-off of each pass is higher (7.43 Hz for 6 Hz at 100 Hz).
    order : int
        Overall order of the zero-lag filter, even: ``order // 2`` forwards, then
        the same backwards. Default 4.
    axis : int
        Time axis.

    Returns
    -------
    ndarray, float64, same shape as ``x``.

    Raises
    ------
    GapError
        If the signal contains NaN or infinite values (fill or trim gaps first).
    ModelError
        If the rate, cut-off or order are invalid, or the signal is too short for
        the edge padding of ``filtfilt`` (3 × (order // 2 + 1) samples, plus one).
    """
    return _zero_lag(x, rate, cutoff, order, axis, "low")


def highpass(x, rate: float, cutoff: float, order: int = 4, axis: int = 0) -> np.ndarray:
    """Zero-lag Butterworth high-pass filter: :func:`lowpass`'s counterpart.

    Same parameters, result and errors as :func:`lowpass`, except that ``cutoff`` (Hz,
    below Nyquist, no default) is the -3 dB frequency of the whole high-pass filter, whose
    design cut-off Winter's correction lowers (module docstring).
    """
    return _zero_lag(x, rate, cutoff, order, axis, "high")


def _zero_lag(x, rate: float, cutoff: float, order: int, axis: int, btype: str) -> np.ndarray:
    """Validate, design (Winter-corrected) and run a forward-backward Butterworth filter."""
    name = f"{btype}pass"
    arr = np.asarray(x, dtype=np.float64)
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 2 or order % 2:
        raise ModelError(f"{name}: order must be a positive even integer (the zero-lag filter's "
                         f"order), got {order!r}")
    if not (isinstance(rate, (int, float, np.number)) and math.isfinite(rate) and rate > 0):
        raise ModelError(f"{name}: sampling rate must be a positive number of Hz, got {rate!r}")
    if not (isinstance(cutoff, (int, float, np.number)) and math.isfinite(cutoff) and cutoff > 0):
        raise ModelError(f"{name}: cut-off must be a positive number of Hz, got {cutoff!r}")
    if arr.ndim == 0:
        raise ModelError(f"{name}: the signal must have at least one dimension")
    if isinstance(axis, bool) or not isinstance(axis, (int, np.integer)) or not -arr.ndim <= axis < arr.ndim:
        raise ModelError(f"{name}: axis {axis!r} is out of range for a signal of shape {arr.shape}")
    axis = int(axis) % arr.ndim
    if not cutoff < 0.5 * rate:
        raise ModelError(f"{name}: cut-off {cutoff:g} Hz is not below the Nyquist frequency "
                         f"({0.5 * rate:g} Hz at {rate:g} Hz)")
    if btype == "low":
        fc = design_cutoff(float(cutoff), float(rate), order)  # in (cutoff, rate / 2)
    else:
        fc = _highpass_design_cutoff(float(cutoff), float(rate), order)  # in (0, cutoff)
    n_design = order // 2
    padlen = 3 * (n_design + 1)
    n = arr.shape[axis]
    if n <= padlen:
        raise ModelError(f"{name}: signal too short to filter: {n} samples along axis {axis}, "
                         f"at least {padlen + 1} needed for order {order}")
    bad = ~np.isfinite(arr)
    if bad.any():
        first = np.argwhere(bad)[0]
        raise GapError(f"{name}: the signal has {int(bad.sum())} missing or infinite samples "
                       f"(first at index {tuple(int(i) for i in first)}): fill the gaps before filtering")
    from scipy.signal import filtfilt  # scipy.signal takes a second to import

    b, a = _butter(n_design, fc, btype, float(rate))
    return filtfilt(b, a, arr, axis=axis, padlen=padlen)


@lru_cache(maxsize=64)
def _butter(n: int, fc: float, btype: str, rate: float):
    """The Butterworth design (b, a), once per (order, cut-off, type, rate): a trial filters
    a few dozen signals with the same few designs, and designing costs about 1 ms."""
    from scipy.signal import butter

    b, a = butter(n, fc, btype=btype, fs=rate)
    b.flags.writeable = False
    a.flags.writeable = False
    return b, a
