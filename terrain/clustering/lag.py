"""The camera -> wheel lag, estimated from the data alone (not in the paper).

The camera sees the floor ahead; the microphone hears it when the wheel gets there, L frames later. Labels are
what the camera shows, so a labelling that follows the audio is late by L frames. The estimate: cluster the audio
frames and the visual frames separately (K-means), and take the shift L in 0..max_lag at which the audio
clustering of frame t + L agrees best (NMI) with the visual clustering of frame t. No ground truth is used; a
modality without terrain structure gives a flat curve, reported as a small ``gain``. A best shift at the search
bound is no estimate (the agreement still rises there): it is reported as 0, with a warning.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from sklearn.cluster import KMeans

from terrain.checks import is_int
from terrain.clustering._validation import as_features
from terrain.clustering.metrics import nmi
from terrain.clustering import quiet


@dataclass(frozen=True)
class LagEstimate:
    frames: int  # audio frame t + frames belongs with camera frame t
    gain: float  # NMI at the estimate minus NMI at zero lag (x100): how much the shift improves agreement
    curve: np.ndarray  # agreement NMI for every shift 0..max_lag
    at_search_bound: bool = False  # the best shift was max_lag: no estimate, so frames is 0 (refused)


def estimate_lag(audio: np.ndarray, visual: np.ndarray, max_lag: int, n_clusters: int,
                 random_state: int = 0, blocks: list[slice] | None = None, warn: bool = True,
                 audio_labels: np.ndarray | None = None) -> LagEstimate:
    """The shift (in frames, 0..``max_lag``) that best aligns audio with vision; see the module docstring.

    ``blocks``: the frames of each recording (drive); frames are paired only within one, and only in the drives
    of which ``max_lag`` is under half (:func:`paired_blocks`), so a short drive neither bounds the search nor is
    paired across its end; ``max_lag`` must be under half the longest. ``warn=False``: an estimate at the search
    bound is refused without a warning (the caller warns with :func:`warn_at_search_bound` where it applies that
    estimate). ``audio_labels``: the audio frames' :func:`kmeans_labels`, where the caller has them already.
    """
    audio = as_features(audio, "audio")
    if not is_int(max_lag):
        raise ValueError(f"max_lag must be a whole number of frames, got {max_lag!r}")
    _check_lags(max_lag, max_lag, blocks or [slice(0, len(audio))], "max_lag")
    curve = agreement_curve(audio, visual, range(max_lag + 1), n_clusters, random_state, blocks, audio_labels)
    best = int(np.argmax(curve))
    if best == max_lag > 0:
        # The agreement still rises at the end of the search: the data support no shift inside it, and applying
        # the bound as if it were an estimate shifted a whole route's audio by 3 s (docs/RESULTS.md, "The
        # camera-wheel lag in the consensus"). No shift then.
        if warn:
            warn_at_search_bound(max_lag, stacklevel=3)
        return LagEstimate(frames=0, gain=0.0, curve=curve, at_search_bound=True)
    return LagEstimate(frames=best, gain=float(curve[best] - curve[0]), curve=curve)


def warn_at_search_bound(max_lag: int, stacklevel: int = 2) -> None:
    """The warning of an estimate refused at the search bound (lag 0 applied)."""
    quiet.warn(f"the camera-wheel lag estimate is at the search bound ({max_lag} frames): not applied (lag 0); "
               "if the camera leads the wheel by more, raise max_lag_frames", stacklevel=stacklevel)


def warn_short_drives(blocks: list[slice], lag: int, stacklevel: int = 2) -> None:
    """Warn of the drives of at most twice ``lag`` frames: shifted by it, at least half of their frames are
    paired with copies of their last audio frame (the wheel never reached what the camera saw there), so
    their pseudo labels rest on little of their own audio. A consensus's member does not warn (terrain.clustering.
    quiet): the consensus does, once."""
    if quiet.fitting_as_member():
        return
    short = [b for b in blocks if b.stop - b.start <= 2 * lag] if lag > 0 else []
    if short:
        spans = ", ".join(f"frames {b.start}-{b.stop - 1}" if b.stop - b.start > 1 else f"frame {b.start}"
                          for b in short[:5]) + (", ..." if len(short) > 5 else "")
        quiet.warn(f"{len(short)} of {len(blocks)} drives are at most twice the camera-wheel lag ({lag} frames) "
                   f"long ({spans}): at least half of their frames are paired with copies of their last audio "
                   "frame, so their pseudo labels rest on little of their own audio", stacklevel=stacklevel)


def longest_lag(blocks: list[slice]) -> int:
    """The largest shift that some drive of ``blocks`` can pair: under half the longest drive (0 for any drive)."""
    return max(0, max(b.stop - b.start for b in blocks) // 2 - 1)


def paired_blocks(blocks: list[slice], max_lag: int) -> list[slice]:
    """The drives whose frames are paired at every shift up to ``max_lag``: those of which it is under half the
    length, rounded down (each then pairs more than half its frames; at shift 0 every drive). The others are
    left out of the estimate, not of the shift applied to them."""
    return [b for b in blocks if max_lag == 0 or max_lag < (b.stop - b.start) // 2]


def _check_lags(low: int, high: int, blocks: list[slice], name: str) -> None:
    if not 0 <= low <= high <= longest_lag(blocks):
        n = max(b.stop - b.start for b in blocks)
        got = f"{low}" if low == high else f"{low}..{high}"
        raise ValueError(f"{name} must be in [0, n_frames / 2) = [0, {max(1, n // 2)}) (longest recording), got {got}")


def kmeans_labels(X: np.ndarray, n_clusters: int, random_state: int = 0) -> np.ndarray:
    """The K-means clustering the agreement between two sides compares (4 starts)."""
    return KMeans(n_clusters, n_init=4, random_state=random_state).fit_predict(X)


def agreement_curve(audio: np.ndarray, visual: np.ndarray, lags, n_clusters: int, random_state: int = 0,
                    blocks: list[slice] | None = None, audio_labels: np.ndarray | None = None) -> np.ndarray:
    """NMI (x100) between the K-means clustering of the audio frames t + lag and of the visual frames t, for
    each of ``lags``. Frames are paired within each of ``blocks``, in the drives of which the largest lag is
    under half (:func:`paired_blocks`); every lag is under half the longest drive. ``audio_labels``: the audio frames'
    :func:`kmeans_labels` with these ``n_clusters`` and ``random_state``, where the caller has them already."""
    audio, visual = as_features(audio, "audio"), as_features(visual, "visual", n_rows=len(audio))
    blocks = blocks or [slice(0, len(audio))]
    lags = list(lags)
    if not all(is_int(lag) for lag in lags):
        raise ValueError(f"lags must be whole numbers of frames, got {lags}")
    if not lags:
        raise ValueError("lags is empty: give at least one shift")
    _check_lags(min(lags), max(lags), blocks, "every lag")
    if audio_labels is not None and len(audio_labels) != len(audio):
        raise ValueError(f"audio_labels has {len(audio_labels)} entries for {len(audio)} frames")
    la = kmeans_labels(audio, n_clusters, random_state) if audio_labels is None else np.asarray(audio_labels)
    lv = kmeans_labels(visual, n_clusters, random_state)
    used = paired_blocks(blocks, max(lags))
    return np.array([nmi(np.concatenate([lv[b][:len(lv[b]) - lag] for b in used]),
                         np.concatenate([la[b][lag:] for b in used])) for lag in lags])


def shift_earlier(X: np.ndarray, frames: int) -> np.ndarray:
    """Row t of the result is row t + ``frames`` of X; the last rows repeat the final one.

    >>> shift_earlier(np.arange(5.0)[:, None], 2).ravel().tolist()
    [2.0, 3.0, 4.0, 4.0, 4.0]
    """
    X = np.asarray(X)
    if frames <= 0:
        return X
    return np.concatenate([X[frames:], np.repeat(X[-1:], min(frames, len(X)), axis=0)])[:len(X)]
