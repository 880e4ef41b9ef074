"""ConsensusClustering: evidence accumulation over neighbouring fits of eq. 1-3 (terrain/clustering/consensus.py)."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import clone

from terrain.clustering import ConsensusClustering, FeatureSwitchingClustering, nmi


def _scene(seed: int = 0, n_stretches: int = 24):
    """Three terrains in stretches; both latents carry them, with noise that over-segments the sequence EM."""
    rng = np.random.default_rng(seed)
    truth = np.repeat(rng.integers(0, 3, n_stretches), rng.integers(30, 80, n_stretches))
    X = {"audio": 2.0 * np.eye(3)[truth] + rng.normal(0, 0.5, (len(truth), 3)),
         "visual": 2.0 * np.eye(3)[truth] + rng.normal(0, 0.8, (len(truth), 3))}
    return truth, X


def _consensus(**kw):
    member = FeatureSwitchingClustering(scale="median", proposal="audio_visual", min_cluster_share=0.05)
    return ConsensusClustering(member, **{"n_clusters": 3, "components_per_cluster": [2, 3], "n_seeds": 2, **kw})


def test_segments_never_cross_a_member_label_change_or_a_drive():
    """Each member's labels are constant on every segment (else the votes read from a segment's first frame
    would misstate the member), and no segment runs across two drives."""
    truth, X = _scene()
    drives = (np.arange(len(truth)) >= len(truth) // 2).astype(int)
    est = _consensus().fit(X, recording_ids=drives)
    assert len(est.members_) == 4 and est.n_sequences_ == est.sequence_ids_.max() + 1
    for member in est.members_:
        per_segment = [np.unique(member.labels_[est.sequence_ids_ == s]) for s in range(est.n_sequences_)]
        assert all(len(u) == 1 for u in per_segment)
    assert all(len(np.unique(drives[est.sequence_ids_ == s])) == 1 for s in range(est.n_sequences_))
    assert est.labels_.shape == truth.shape and est.n_clusters_ == 3
    assert np.array_equal(est.labels_, est.sequence_labels_[est.sequence_ids_])


def test_members_are_the_neighbouring_settings_and_identical_members_give_their_own_labels():
    truth, X = _scene(1)
    est = _consensus().fit(X)
    settings = [(m.components_per_cluster, m.random_state, m.n_clusters) for m in est.members_]
    assert settings == [(2, 0, 3), (2, 1, 3), (3, 0, 3), (3, 1, 3)]
    assert 0 <= est.member_agreement_ <= 100 and 0 <= est.visual_share_ <= 1
    # one setting repeated: every member agrees, so the consensus is that fit's partition
    same = ConsensusClustering(FeatureSwitchingClustering(scale="median"), n_clusters=3,
                               components_per_cluster=[3, 3], n_seeds=1).fit(X)
    assert same.member_agreement_ == pytest.approx(100.0)
    assert nmi(same.members_[0].labels_, same.labels_) == pytest.approx(100.0)


def test_the_segment_bound_keeps_every_frame_labelled():
    """max_segments below the segment count: the light segments join by agreement, no frame is left out, the
    result stays close to the unbounded one, and a light segment whose votes equal a kept one's takes its
    cluster (by average agreement it could land elsewhere)."""
    truth, X = _scene(2)
    full = _consensus().fit(X)
    bounded = _consensus(max_segments=10).fit(X)
    assert full.n_sequences_ > 10 and bounded.labels_.shape == truth.shape
    assert set(np.unique(bounded.labels_)) == {0, 1, 2}
    assert nmi(full.labels_, bounded.labels_) > 60
    # segments every member labels alike are one vote: they never end in different clusters
    votes = np.stack([m.labels_ for m in bounded.members_], axis=1)
    for tup in np.unique(votes, axis=0):
        assert len(np.unique(bounded.labels_[(votes == tup).all(1)])) == 1


def test_is_a_scikit_learn_estimator():
    est = _consensus()
    copy = clone(est)
    assert copy.get_params()["estimator__scale"] == "median" and copy.feature_keys == ("audio", "visual")
    assert len(copy.fit_predict(_scene()[1])) == len(_scene()[0])


@pytest.mark.parametrize("params, message", [
    ({"estimator": None}, r"estimator is None"),
    ({"components_per_cluster": []}, r"components_per_cluster must be a non-empty list of positive ints, got \[\]"),
    ({"components_per_cluster": [2, 0]}, r"components_per_cluster must be a non-empty list of positive ints"),
    ({"components_per_cluster": "4"}, r"components_per_cluster must be a non-empty list"),
    ({"n_seeds": 0}, r"n_seeds must be a positive int, got 0"),
    ({"max_segments": 1.5}, r"max_segments must be a positive int, got 1.5"),
    ({"components_per_cluster": [3], "n_seeds": 1}, r"a consensus needs at least 2 members, got 1 component"),
])
def test_bad_parameters_are_refused_with_their_name(params, message):
    est = _consensus()
    est.set_params(**params)
    with pytest.raises(ValueError, match=message):
        est.fit(_scene()[1])


def test_members_fitted_in_threads_give_the_same_labels(monkeypatch):
    """n_jobs only changes the time: members sharing state (the EM memo, a generator) would show. The memo is
    emptied before each fit, so the threaded fit runs its own EMs instead of reading the serial fit's."""
    from collections import OrderedDict

    from terrain.clustering import mixture

    truth, X = _scene(3)
    fits = []
    for n_jobs in (1, 3):
        monkeypatch.setattr(mixture, "_MEMO", OrderedDict())
        fits.append(_consensus(n_jobs=n_jobs, components_per_cluster=[2, 3, 4]).fit(X))
        assert len(mixture._MEMO) == 6  # six distinct EMs were fitted (and memoised) in this fit
    np.testing.assert_array_equal(fits[0].labels_, fits[1].labels_)
    assert [m.random_state for m in fits[1].members_] == [0, 1, 0, 1, 0, 1]


@pytest.mark.parametrize("member", [{}, {"n_sequence_components": 5}])
def test_members_whose_em_size_is_fixed_differ_by_seed(member):
    """With n_clusters="auto" (BIC picks the EM size) or a fixed n_sequence_components, the component counts do
    not change the member: the members then get distinct seeds, or the consensus would count one fit thrice."""
    truth, X = _scene(3)
    est = ConsensusClustering(FeatureSwitchingClustering(scale="median", **member),
                              n_clusters="auto" if not member else 3, components_per_cluster=[2, 3], n_seeds=2,
                              max_clusters=4).fit(X)
    assert [m.random_state for m in est.members_] == [0, 1, 2, 3]
    assert all(m.max_clusters == 4 for m in est.members_)
    assert 2 <= est.n_clusters_ <= 4
