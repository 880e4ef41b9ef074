"""Per-frame EM (Gaussian mixture) and K-means, with an automatic component count."""

from __future__ import annotations

import numpy as np
from sklearn.cluster import KMeans
from sklearn.metrics import silhouette_score
from sklearn.mixture import GaussianMixture


def fit_gmm(X: np.ndarray, n_components: int | str, covariance_type: str = "full", random_state: int = 0,
            max_components: int = 10, n_init: int = 1) -> np.ndarray:
    """EM labels per row; ``"auto"`` picks the component count by BIC (the mixture's own model selection)."""
    if n_components == "auto":
        fits = [_gmm(X, k, covariance_type, random_state, n_init) for k in range(1, min(max_components, len(X)) + 1)]
        best = min(fits, key=lambda g: g.bic(X))
        return best.predict(X)
    return _gmm(X, min(int(n_components), len(X)), covariance_type, random_state, n_init).predict(X)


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
