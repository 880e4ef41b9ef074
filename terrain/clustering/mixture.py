"""Per-frame EM (Gaussian mixture) and K-means, with an automatic component count."""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict

import numpy as np
from sklearn.cluster import KMeans
from sklearn.metrics import silhouette_score
from sklearn.mixture import GaussianMixture
from threadpoolctl import threadpool_limits

from terrain.clustering._validation import check_positive_int_or_none


# The labels of the last few fits, by (data, parameters). A run's clustering stage fits the same EM several times
# on the same latents: `ours` and `ours_no_switch` share their sequence EM, `ours_unscaled` and the audio EM
# baseline theirs, and `experiment=ours_plus` fits its nine-member consensus twice (as the run's clustering and
# as the baseline of that name). A seeded fit is deterministic, so the memo changes no result, only the time
# (bench/clustering_scale.py --methods stage). The lock: a consensus fits its members in threads.
_MEMO: OrderedDict[bytes, np.ndarray] = OrderedDict()
_MEMO_SIZE = 16
_MEMO_LOCK = threading.Lock()


def _fingerprint(X: np.ndarray, *params) -> bytes:
    digest = hashlib.blake2b(repr((X.shape, X.dtype.str, params)).encode(), digest_size=32)
    digest.update(np.ascontiguousarray(X).view(np.uint8).reshape(-1))
    return digest.digest()


def fit_gmm(X: np.ndarray, n_components: int | str, covariance_type: str = "full", random_state: int = 0,
            max_components: int = 10, n_init: int = 1, max_fit_rows: int | None = None) -> np.ndarray:
    """EM labels per row; ``"auto"`` picks the component count by BIC (the mixture's own model selection).

    ``max_fit_rows``: above it the mixture is fitted on every ceil(n / max_fit_rows)-th row (evenly spread: at 30
    fps neighbouring frames are near duplicates; at most ``max_fit_rows`` rows) and every row is then labelled by
    it, so an hour-long drive costs what a few minutes do; None fits on all rows. The component count is capped
    by the rows fitted on, and ``"auto"``'s BIC is that of the sample."""
    X = np.asarray(X)
    check_positive_int_or_none(max_fit_rows, "max_fit_rows")
    seeded = isinstance(random_state, (int, np.integer))  # an unseeded or Generator-seeded fit is not a function
    key = _fingerprint(X, n_components, covariance_type, int(random_state), max_components, n_init,
                       max_fit_rows) if seeded else None
    with _MEMO_LOCK:
        if key in _MEMO:
            _MEMO.move_to_end(key)
            return _MEMO[key].copy()
    step = -(-len(X) // max_fit_rows) if max_fit_rows else 1
    sample = X[::step]
    # One BLAS thread: EM's per-component products are small, and OpenBLAS's threads made these fits several
    # times slower on the 2-core machine (same labels; docs/BENCHMARKS.md, clustering).
    with threadpool_limits(limits=1, user_api="blas"):
        if n_components == "auto":
            fits = [_gmm(sample, k, covariance_type, random_state, n_init)
                    for k in range(1, min(max_components, len(sample)) + 1)]
            labels = min(fits, key=lambda g: g.bic(sample)).predict(X)
        else:
            labels = _gmm(sample, min(int(n_components), len(sample)), covariance_type, random_state,
                          n_init).predict(X)
    if key is None:
        return labels
    with _MEMO_LOCK:
        _MEMO[key] = labels.copy()
        while len(_MEMO) > _MEMO_SIZE:
            _MEMO.popitem(last=False)
    return labels


def _gmm(X, k, covariance_type, random_state, n_init=1) -> GaussianMixture:
    return GaussianMixture(n_components=k, covariance_type=covariance_type, reg_covar=1e-4, n_init=n_init,
                           random_state=random_state).fit(X)


def fit_kmeans(X: np.ndarray, n_clusters: int | str, random_state: int = 0, max_clusters: int = 10) -> np.ndarray:
    """K-means labels; ``"auto"`` picks K by silhouette on up to 3000 rows."""
    if n_clusters == "auto":
        rng = np.random.default_rng(random_state)
        sample = rng.choice(len(X), size=min(3000, len(X)), replace=False)
        best, best_score = None, -np.inf
        for k in range(2, min(max_clusters, len(X) - 1) + 1):
            km = KMeans(k, n_init=10, random_state=random_state).fit(X)
            score = silhouette_score(X[sample], km.labels_[sample]) if len(np.unique(km.labels_[sample])) > 1 else -1
            if score > best_score:
                best, best_score = km.labels_, score
        return best
    return KMeans(int(n_clusters), n_init=10, random_state=random_state).fit_predict(X)
