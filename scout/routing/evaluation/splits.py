"""Object-disjoint train+val / test splits with k folds over train+val (all lightings of an object together).

`split_reference` reproduces scout-model-routing/scout utils/dataset.py
`k_fold_trainval_test_multi_object_styles` (k = 5, test_split = 0.2) seed by seed:
unique objects are enumerated in np.unique order (sorted; that is what the reference code calls, not
first-appearance order), shuffled by the legacy Mersenne Twister seeded with `seed` (the same stream
as np.random.seed(seed); np.random.shuffle, without touching numpy's global state), the first
int(0.2·n_objects) go to test, and KFold(5, shuffle=True, random_state=seed) splits the rest.
`split_cross_dataset` trains on other datasets and measures on every view of one dataset.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from scout.errors import InvalidInputError

# Order as in the reference `object_styles`; the first matching suffix is stripped, once.
LIGHTING_SUFFIXES = ("_realistic", "_surround2", "_flash2")
SPLITS = ("reference", "scout")


@dataclass(frozen=True)
class Split:
    """Row indices (ascending, i.e. data order) of test, train+val and each fold's (train, val)."""

    test: np.ndarray
    train_val: np.ndarray
    folds: tuple[tuple[np.ndarray, np.ndarray], ...]
    test_objects: np.ndarray
    train_val_objects: np.ndarray


def split_lighting(name: str) -> tuple[str, str]:
    """(object, lighting) from a released name: `003_cracker_box_flash2` → ('003_cracker_box', 'flash2');
    a name without a lighting suffix gives lighting ''."""
    for suffix in LIGHTING_SUFFIXES:
        if name.endswith(suffix):
            return name[: -len(suffix)], suffix[1:]
    return name, ""


def strip_lighting(name: str) -> str:
    """Object name without its lighting suffix (`_realistic`, `_surround2`, `_flash2`), if any."""
    return split_lighting(name)[0]


def object_groups(names: Sequence[str] | np.ndarray) -> np.ndarray:
    """Per row, the object it shows (lighting suffix stripped) as a string array."""
    groups = np.array([strip_lighting(str(n)) for n in names])
    if groups.ndim != 1 or len(groups) == 0:
        raise InvalidInputError("split needs a non-empty 1-D list of per-row object names")
    return groups


def _rows_of(groups: np.ndarray, objects: np.ndarray) -> np.ndarray:
    """Ascending row indices whose object is in `objects`."""
    return np.flatnonzero(np.isin(groups, objects))


def _kfold(items: np.ndarray, n_folds: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """scikit-learn's KFold(n_folds, shuffle=True, random_state=seed) index pairs over ``items``."""
    from sklearn.model_selection import KFold  # here: sklearn (with pandas) costs ~1 s to import in every CLI run

    return list(KFold(n_splits=n_folds, shuffle=True, random_state=seed).split(items))


def _split_from_order(groups: np.ndarray, shuffled: np.ndarray, n_test: int, n_folds: int,
                      fold_seed: int) -> Split:
    """Test = first n_test shuffled objects; KFold(shuffle, fold_seed) over the remaining objects."""
    test_objs, tv_objs = shuffled[:n_test], shuffled[n_test:]
    if len(tv_objs) < n_folds:
        raise InvalidInputError(f"{len(tv_objs)} train+val objects cannot make {n_folds} folds; "
                                f"add objects or lower the fold count")
    folds = tuple(
        (_rows_of(groups, tv_objs[tr]), _rows_of(groups, tv_objs[va]))
        for tr, va in _kfold(tv_objs, n_folds, fold_seed)
    )
    return Split(_rows_of(groups, test_objs), _rows_of(groups, tv_objs), folds, test_objs, tv_objs)


def split_reference(objects: Sequence[str] | np.ndarray, seed: int, test_fraction: float = 0.2,
                    n_folds: int = 5) -> Split:
    """The release's split for `seed` (see module docstring).

    Pass the release's per-row names (all_metadata column 0, lighting suffixes allowed): the sorted
    order of these names decides which objects the seed sends to test, so other identifiers (hashes,
    ids) give a valid object-disjoint split but not the release's.
    """
    groups = object_groups(objects)
    shuffled = np.unique(groups)
    np.random.RandomState(seed).shuffle(shuffled)
    return _split_from_order(groups, shuffled, int(len(shuffled) * test_fraction), n_folds, seed)


def split_objects(objects: Sequence[str] | np.ndarray, seed: int, test_fraction: float = 0.2,
                  n_folds: int = 5) -> Split:
    """scout's own object-disjoint split: a PCG64 permutation of the sorted objects, at least one test object."""
    groups = object_groups(objects)
    unique = np.unique(groups)
    shuffled = unique[np.random.default_rng(seed).permutation(len(unique))]
    n_test = max(1, int(round(len(unique) * test_fraction)))
    return _split_from_order(groups, shuffled, n_test, n_folds, seed)


@dataclass(frozen=True)
class CrossDatasetSplit:
    """Train on every object of the ``train`` datasets, measure on every view of ``test`` (one dataset)."""

    train: tuple[str, ...]
    test: str

    def __post_init__(self) -> None:
        object.__setattr__(self, "train", tuple(str(d) for d in self.train))
        if not self.train or not self.test:
            raise InvalidInputError("a cross-dataset split needs at least one training dataset and a test dataset")
        if self.test in self.train:
            raise InvalidInputError(f"test dataset {self.test!r} is also a training dataset; a cross-dataset split "
                                    "measures on a dataset the router never saw")
        if len(set(self.train)) != len(self.train):
            raise InvalidInputError(f"training datasets {list(self.train)} list a dataset twice")

    @property
    def label(self) -> str:
        """How results record the split: ``cross:A,B->C``."""
        return f"cross:{','.join(self.train)}->{self.test}"


def split_cross_dataset(objects: Sequence[str] | np.ndarray, datasets: Sequence[str] | np.ndarray,
                        spec: CrossDatasetSplit, seed: int, n_folds: int = 5) -> Split:
    """Test = every row of ``spec.test``; train+val = every row of ``spec.train``, its k folds by
    KFold(shuffle, seed) over the training objects. The seed changes only the training side; rows of
    other datasets take no part. Objects are told apart by (dataset, name), so equal names never merge."""
    labels = np.asarray([str(d) for d in datasets])
    if len(labels) != len(objects):
        raise InvalidInputError(f"{len(labels)} dataset labels for {len(objects)} rows; give one per row")
    present = sorted(set(labels.tolist()))
    absent = [d for d in (*spec.train, spec.test) if d not in present]
    if absent:
        raise InvalidInputError(f"datasets {absent} have no rows in this data (present: {present}); load scores "
                                f"and features of every dataset of the split {spec.label}")
    groups = np.char.add(np.char.add(labels, "/"), object_groups(objects).astype(str))
    train_objs = np.unique(groups[np.isin(labels, spec.train)])
    test_objs = np.unique(groups[labels == spec.test])
    if len(train_objs) < n_folds:
        raise InvalidInputError(f"{len(train_objs)} training objects cannot make {n_folds} folds; add objects")
    folds = tuple((_rows_of(groups, train_objs[tr]), _rows_of(groups, train_objs[va]))
                  for tr, va in _kfold(train_objs, n_folds, seed))
    return Split(_rows_of(groups, test_objs), _rows_of(groups, train_objs), folds, test_objs, train_objs)


SplitSpec = str | CrossDatasetSplit


def split_label(spec: SplitSpec) -> str:
    """The split's name as results record it."""
    return spec.label if isinstance(spec, CrossDatasetSplit) else str(spec)


def make_split(kind: SplitSpec, objects: Sequence[str] | np.ndarray, seed: int,
               datasets: Sequence[str] | np.ndarray | None = None) -> Split:
    """The named split: 'reference' (the release's recipe), 'scout' (own PCG64 recipe) or a CrossDatasetSplit
    (needs each row's dataset)."""
    if isinstance(kind, CrossDatasetSplit):
        if datasets is None:
            raise InvalidInputError(f"split {kind.label} needs each row's dataset; pass datasets=")
        return split_cross_dataset(objects, datasets, kind, seed)
    if kind == "reference":
        return split_reference(objects, seed)
    if kind == "scout":
        return split_objects(objects, seed)
    raise InvalidInputError(f"unknown split {kind!r}; use one of {SPLITS} or a CrossDatasetSplit")
