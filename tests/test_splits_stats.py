"""The reference split reproduced seed by seed; statistics conventions; policy frequencies."""

import numpy as np
import pandas as pd
import pytest
from scipy import stats
from sklearn.model_selection import KFold

from scout.errors import InvalidInputError
from scout.routing.evaluation.splits import split_lighting, split_objects, split_reference, strip_lighting
from scout.routing.evaluation.stats import (
    count_significant, elevation_band, mean_se, normalized_both, normalized_by_baseline, paired_one_sided,
    policy_frequencies,
)


def ycb_like_names(n_objects=53, seed=0):
    """Per-row names like the YCB release: object + lighting suffix, rows not sorted by object."""
    rng = np.random.default_rng(seed)
    objs = [f"{i:03d}_object_{chr(97 + i % 26)}" for i in rng.permutation(n_objects) + 2]
    rows = [f"{o}{s}" for o in objs for s in ("_flash2", "_surround2", "_realistic") for _ in range(4)]
    return np.array(rows)[rng.permutation(len(rows))]


def recipe(names, seed):
    """The release's recipe written out (np.random.seed + shuffle of np.unique + KFold), as row masks."""
    styles = ["_realistic", "_surround2", "_flash2"]
    cleaned = []
    for n in names:
        for s in styles:
            if n.endswith(s):
                n = n[: -len(s)]
                break
        cleaned.append(n)
    cleaned = np.array(cleaned)
    objs = np.unique(cleaned)
    np.random.seed(seed)
    shuffled = objs.copy()
    np.random.shuffle(shuffled)
    n_test = int(len(shuffled) * 0.2)
    test_objs, tv_objs = shuffled[:n_test], shuffled[n_test:]
    test = np.array([o in set(test_objs) for o in cleaned])
    tv = np.array([o in set(tv_objs) for o in cleaned])
    folds = [(np.array([o in set(tv_objs[a]) for o in cleaned]), np.array([o in set(tv_objs[b]) for o in cleaned]))
             for a, b in KFold(n_splits=5, shuffle=True, random_state=seed).split(tv_objs)]
    return test, tv, folds, test_objs


@pytest.mark.parametrize("seed", [50, 51, 123, 199])
def test_reference_split_reproduces_the_recipe(seed):
    names = ycb_like_names()
    state = np.random.get_state()
    sp = split_reference(names, seed)
    assert all(np.array_equal(a, b) for a, b in zip(state, np.random.get_state()))  # global RNG untouched
    test, tv, folds, test_objs = recipe(names, seed)
    assert np.array_equal(sp.test, np.flatnonzero(test))
    assert np.array_equal(sp.train_val, np.flatnonzero(tv))
    assert np.array_equal(sp.test_objects, test_objs)
    assert len(sp.folds) == 5
    for (tr, va), (tr_mask, va_mask) in zip(sp.folds, folds):
        assert np.array_equal(tr, np.flatnonzero(tr_mask)) and np.array_equal(va, np.flatnonzero(va_mask))


def test_reference_split_with_gso_names_without_suffix():
    names = np.repeat([f"gso_{i:04d}" for i in range(61)], 15)
    sp = split_reference(names, 77)
    test, tv, _, _ = recipe(names, 77)
    assert np.array_equal(sp.test, np.flatnonzero(test)) and len(sp.test) == int(61 * 0.2) * 15


def test_splits_are_object_disjoint_with_lightings_together():
    names = ycb_like_names()
    for sp in (split_reference(names, 60), split_objects(names, 60)):
        objs = np.array([strip_lighting(n) for n in names])
        assert not set(objs[sp.test]) & set(objs[sp.train_val])
        assert len(sp.test) + len(sp.train_val) == len(names)
        for tr, va in sp.folds:
            assert not set(objs[tr]) & set(objs[va])
    a, b = split_objects(names, 3), split_objects(names, 3)
    assert np.array_equal(a.test, b.test) and not np.array_equal(a.test, split_objects(names, 4).test)


def test_split_lighting():
    assert split_lighting("003_cracker_box_flash2") == ("003_cracker_box", "flash2")
    assert split_lighting("003_cracker_box_realistic") == ("003_cracker_box", "realistic")
    assert split_lighting("Android_Figure") == ("Android_Figure", "")
    with pytest.raises(InvalidInputError):
        split_reference(np.array(["a", "b", "c"]), 0)  # too few objects for 5 folds


def test_standard_error_conventions():
    x = np.array([1.0, 2.0, 4.0, 7.0])
    assert mean_se(x).se == pytest.approx(np.std(x) / 2)
    assert mean_se(x, ddof=1).se == pytest.approx(pd.Series(x).sem())
    base = np.array([2.0, 3.0, 4.0, 7.0])  # mean 4
    both = normalized_both(x, base)
    assert both["ycb"].mean == pytest.approx(3.5 / 4)
    assert both["ycb"].se == pytest.approx(np.std(x) / 2 / 4)
    assert both["gso"].se == pytest.approx(pd.Series(x).sem() / 4)
    assert normalized_by_baseline(base, base).mean == 1.0
    with pytest.raises(InvalidInputError):
        normalized_by_baseline(x, np.zeros(4))


def test_paired_one_sided_matches_scipy():
    rng = np.random.default_rng(0)
    ours = rng.normal(1.0, 0.1, 150)
    theirs = ours + rng.normal(0.05, 0.05, 150)
    t = paired_one_sided(ours, theirs)
    assert t.improve == pytest.approx(stats.ttest_rel(ours, theirs, alternative="less").pvalue)
    assert t.improve < 1e-6 and t.deteriorate > 0.99
    assert count_significant([t, paired_one_sided(theirs, ours)]) == (1, 1)


def test_policy_frequencies_by_group():
    chosen = np.array([0, 0, 1, 2, 2, 2])
    best = np.array([0, 1, 1, 2, 0, 2])
    groups = elevation_band([35, 45, 60, 75, 85, 85])
    df = policy_frequencies(chosen, best, groups, ["A", "B", "C"])
    low = df[df.group == "low"].set_index("model")
    high = df[df.group == "high"].set_index("model")
    assert low.loc["A", "chosen"] == pytest.approx(2 / 3) and low.loc["B", "best"] == pytest.approx(2 / 3)
    assert high.loc["C", "chosen"] == 1.0 and high.loc["A", "best"] == pytest.approx(1 / 3)
    assert (df.groupby("group")[["chosen", "best"]].sum() == 1.0).all().all()
    assert elevation_band([90.0, 67.5, np.nan, None]).tolist() == ["high", "low", "unknown", "unknown"]
