"""analysis.synergies: NMF recovers known synergies; similarity metrics; the experimental set."""
import numpy as np
import pytest

from predgait.analysis.synergies import extract_synergies, pearson_r, r_squared, synergy_similarity, vaf
from predgait.data.neuro import load_synergies
from predgait.data.subject import SubjectFiles


def _synthetic(m=43, n=4, T=101, seed=3):
    rng = np.random.default_rng(seed)
    W = rng.uniform(0, 1, (m, n)) ** 3
    W /= W.max(axis=0)
    t = np.linspace(0, 1, T)
    H = np.vstack([np.exp(-((t - c) / 0.08) ** 2) for c in np.linspace(0.1, 0.85, n)])
    return W, H


def test_nmf_recovers_synthetic_synergies():
    W, H = _synthetic()
    We, He, v = extract_synergies(W @ H, 4)
    assert v > 0.999 and vaf(W @ H, We, He) == pytest.approx(v)
    sim = synergy_similarity(We, He, W, H)
    assert sim["pairs"] == [0, 1, 2, 3]                  # sorted by activation peak, like the truth
    assert min(sim["weights_r"]) > 0.99 and min(sim["activations_r"]) > 0.99
    assert min(sim["weights_r2"]) > 0.97
    np.testing.assert_allclose(We.max(axis=0), 1.0)


def test_fewer_synergies_account_for_less():
    W, H = _synthetic()
    assert extract_synergies(W @ H, 2)[2] < extract_synergies(W @ H, 4)[2] - 0.01


def test_similarity_is_permutation_invariant_and_one_for_identical_sets():
    W, H = _synthetic()
    perm = [2, 0, 3, 1]
    s = synergy_similarity(W[:, perm], H[perm], W, H)
    assert s["pairs"] == perm
    assert s["mean_weights_r"] == pytest.approx(1.0) and s["mean_activations_r"] == pytest.approx(1.0)
    assert s["mean_weights_r2"] == pytest.approx(1.0)


def test_metric_definitions():
    x = np.array([1.0, 2.0, 3.0, 5.0])
    assert pearson_r(x, 2 * x + 1) == pytest.approx(1.0) and pearson_r(x, -x) == pytest.approx(-1.0)
    assert r_squared(x, x) == 1.0 and r_squared(x, np.full(4, x.mean())) == pytest.approx(0.0)
    assert r_squared(x, 2 * x + 1) < 0          # correlated but not equal: R² penalizes the offset
    with pytest.raises(ValueError):
        extract_synergies(np.full((3, 5), np.nan), 2)
    with pytest.raises(ValueError):
        synergy_similarity(np.ones((43, 3)), None, np.ones((43, 4)))


def test_experimental_synergies_are_self_consistent():
    """Re-extracting 4 synergies from the experimental W·H gives back the experimental set."""
    syn = load_synergies(SubjectFiles.locate().synergies)
    for side in ("l", "r"):
        W, H = syn.weights(side, 4), syn.activations(side, 4)
        assert W.shape == (43, 4) and H.shape == (4, 303)
        We, He, v = extract_synergies(W @ H, 4, restarts=3)
        assert v > 0.98
        s = synergy_similarity(We, He, W, H, samples=303)
        assert s["mean_weights_r"] > 0.9, s
