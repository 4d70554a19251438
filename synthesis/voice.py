"""Voice quality, level and loudness of synthetic speech: spectral tilt, gain, no clipping.

eSpeak NG's parameters move pitch, range, rate and level only. Emotional voices also differ in
voice quality: hot anger and elation put more energy in the high frequencies (a tenser voice,
flatter spectral tilt), sadness less (Banse & Scherer 1996; Scherer 2003). A high-shelf filter
above 1 kHz gives each emotion its tilt (``Prosody.tilt_db``), and its level is a gain
(``Prosody.gain_db``) applied in floating point, so no emotion clips inside the synthesiser.
Every signal is then kept at least ``HEADROOM_DB`` below full scale (peak normalisation only
when needed, so the emotions' levels keep their order).

``match_loudness`` sets a signal to a loudness target in LUFS (EBU R128 / ITU-R BS.1770-4,
through pyloudnorm), so that an experimenter can remove loudness as a cue.
"""

from __future__ import annotations

import numpy as np

HEADROOM_DB = 1.0  # peaks stay at or below -1 dBFS (EBU R128's true-peak ceiling)
SHELF_HZ = 1000.0
FULL_SCALE = 32767.0
_MIN_LOUDNESS_S = 0.4  # BS.1770 gating blocks are 400 ms


def high_shelf(samples: np.ndarray, sample_rate: int, gain_db: float) -> np.ndarray:
    """Return float samples through an RBJ high-shelf biquad (corner SHELF_HZ, slope 1)."""
    from scipy.signal import lfilter

    x = np.asarray(samples, dtype=float)
    if gain_db == 0:
        return x
    a = 10 ** (gain_db / 40)
    w0 = 2 * np.pi * SHELF_HZ / sample_rate
    alpha = np.sin(w0) / 2 * np.sqrt(2)  # shelf slope S = 1
    cos_w0, root = np.cos(w0), 2 * np.sqrt(a) * alpha
    b = [
        a * ((a + 1) + (a - 1) * cos_w0 + root),
        -2 * a * ((a - 1) + (a + 1) * cos_w0),
        a * ((a + 1) + (a - 1) * cos_w0 - root),
    ]
    den = [
        (a + 1) - (a - 1) * cos_w0 + root,
        2 * ((a - 1) - (a + 1) * cos_w0),
        (a + 1) - (a - 1) * cos_w0 - root,
    ]
    return lfilter(np.array(b) / den[0], np.array(den) / den[0], x)


def peak_dbfs(samples: np.ndarray) -> float:
    """Return the sample peak in dB re full scale (int16)."""
    peak = float(np.max(np.abs(np.asarray(samples, dtype=float)))) if len(samples) else 0.0
    return 20 * np.log10(max(peak, 1e-9) / FULL_SCALE)


def to_int16(samples: np.ndarray, *, headroom_db: float = HEADROOM_DB) -> np.ndarray:
    """Return float samples as int16, scaled down only if a peak would pass -headroom dBFS."""
    x = np.asarray(samples, dtype=float)
    ceiling = FULL_SCALE * 10 ** (-headroom_db / 20)
    peak = float(np.max(np.abs(x))) if len(x) else 0.0
    if peak > ceiling:
        x = x * (ceiling / peak)
    return np.rint(x).astype(np.int16)


def shape_voice(
    samples: np.ndarray, sample_rate: int, *, tilt_db: float = 0.0, gain_db: float = 0.0
) -> np.ndarray:
    """Apply spectral tilt and gain to int16 speech; return int16 within the headroom."""
    shaped = high_shelf(samples, sample_rate, tilt_db) * 10 ** (gain_db / 20)
    return to_int16(shaped)


def loudness_lufs(samples: np.ndarray, sample_rate: int) -> float:
    """Return the integrated loudness (ITU-R BS.1770-4, LUFS) of int16 samples."""
    import pyloudnorm

    x = np.asarray(samples, dtype=float) / FULL_SCALE
    if len(x) < _MIN_LOUDNESS_S * sample_rate:
        raise ValueError(
            f"loudness needs at least {_MIN_LOUDNESS_S} s of audio, "
            f"got {len(x) / sample_rate:.3f} s"
        )
    return float(pyloudnorm.Meter(sample_rate).integrated_loudness(x))


def match_loudness(samples: np.ndarray, sample_rate: int, target_lufs: float) -> np.ndarray:
    """Return int16 samples at ``target_lufs`` integrated loudness (peaks kept in headroom).

    If the target would push a peak past -1 dBFS the signal is scaled down to the ceiling
    instead (it then stays below the target; the stimulus report shows the measured value).
    """
    if not -60.0 <= target_lufs <= -5.0:
        raise ValueError(f"loudness target {target_lufs} LUFS is outside -60..-5")
    gain_db = target_lufs - loudness_lufs(samples, sample_rate)
    return to_int16(np.asarray(samples, dtype=float) * 10 ** (gain_db / 20))
