"""Feature-block ablation: how much of the oracle's gap each block of the handcrafted features closes for kNN,
LR and SCOUT on C₀ (the paper's protocol, per seed), with all blocks and with each block left out.

Gap closed = (regret of the input-agnostic router - the router's) / (input-agnostic - oracle), over each
seed's test objects; a block's share is the drop in gap closed when it is left out. Prints figures, asserts
nothing. On a built warehouse (`scout benchmark-data`); --quick runs the same code on a synthetic matrix
with the handcrafted layout (scout.routing.evaluation.synthetic), which checks the mechanics, not the features.

    .venv/bin/python benchmarks/bench_features.py --data-dir DIR [--dataset builtin] [--metric dcd]
        [--seeds 50-59] [--routers knn,lr,scout] [--quick]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import numpy as np
import torch

from cli.options import parse_seeds
from scout.features.handcrafted import BLOCKS, DIM
from scout.routing.evaluation.protocol import evaluate_seed
from scout.routing.evaluation.synthetic import synthetic_scores
from scout.routing.registry import make_router

BASELINES = ("mean", "oracle")  # they read no features: computed once per seed


def block_columns() -> dict[str, np.ndarray]:
    """Each block's column indices in the handcrafted vector (BLOCKS order)."""
    out, start = {}, 0
    for name, size in BLOCKS:
        out[name] = np.arange(start, start + size)
        start += size
    return out


def c0_regret(data: dict, X: np.ndarray, router: str, seed: int, metric: str) -> float:
    result = evaluate_seed(X, data["S"], data["objects"], data["categories"], data["kinds"], data["higher_is_better"],
                           lambda name: make_router(name, metric=metric), router, seed, subspaces=["c0"], families=[],
                           scanner=data.get("scanner"))
    return result.subspaces["c0"].regret


def ablation(data: dict, routers: list[str], seeds: list[int], metric: str) -> dict[tuple[str, str], list[float]]:
    """{(variant, router): gap closed per seed}; variants 'all' and '-<block>'."""
    columns = block_columns()
    variants = {"all": np.arange(DIM), **{f"-{b}": np.setdiff1d(np.arange(DIM), cols) for b, cols in columns.items()}}
    out: dict[tuple[str, str], list[float]] = {}
    for seed in seeds:
        mean, oracle = (c0_regret(data, data["X"], r, seed, metric) for r in BASELINES)
        for variant, keep in variants.items():
            X = np.ascontiguousarray(data["X"][:, keep])
            for router in routers:
                regret = c0_regret(data, X, router, seed, metric)
                out.setdefault((variant, router), []).append((mean - regret) / (mean - oracle) if mean > oracle
                                                             else float("nan"))
    return out


def warehouse_data(data_dir: Path, dataset: str, metric: str) -> dict:
    from warehouse import Warehouse
    from warehouse.matrix import load_training_data, resolve_extractor

    wh = Warehouse(data_dir, read_only=True)
    name, version = resolve_extractor(wh, None, dataset)
    m = load_training_data(wh, metric, name, version, dataset)
    if m.X.shape[1] != DIM:
        raise SystemExit(f"{dataset}: features {name} v{version} have {m.X.shape[1]} columns, not the handcrafted {DIM}")
    has_inv = any(k != "viewpoint_dependent" for k in m.kinds)
    return {"X": m.X, "S": m.S, "objects": m.objects, "categories": m.categories, "kinds": list(m.kinds),
            "higher_is_better": m.higher_is_better, "scanner": None if has_inv else "perfect",
            "label": f"{dataset}: {len(m.X)} views of {len(set(m.objects))} objects, {len(m.models)} models, {metric}"}


def synthetic_data() -> dict:
    d = synthetic_scores(n_objects=24, views=6, n_categories=4, d=DIM, seed=0)
    return {"X": d.X, "S": d.S, "objects": d.objects, "categories": d.categories, "kinds": list(d.kinds),
            "higher_is_better": False, "scanner": None, "label": "synthetic 24 objects x 6 views (mechanics only)"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data-dir", type=Path)
    parser.add_argument("--dataset", action="append", help="dataset(s) of the warehouse (default: every one)")
    parser.add_argument("--metric", default="dcd")
    parser.add_argument("--seeds", default="50-59")
    parser.add_argument("--routers", default="knn,lr,scout")
    parser.add_argument("--quick", action="store_true", help="a synthetic matrix, 2 seeds, kNN and LR")
    args = parser.parse_args()
    torch.set_num_threads(1)
    if args.quick:
        sets, seeds, routers = [synthetic_data()], [50, 51], ["knn", "lr"]
    else:
        if args.data_dir is None:
            parser.error("--data-dir DIR (a built warehouse) or --quick")
        from warehouse import Warehouse

        names = args.dataset or [r[0] for r in Warehouse(args.data_dir, read_only=True).rows(
            "SELECT DISTINCT dataset FROM objects ORDER BY 1")]
        sets, seeds, routers = ([warehouse_data(args.data_dir, n, args.metric) for n in names],
                                parse_seeds(args.seeds), args.routers.split(","))
    print(f"load average before {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; seeds {seeds[0]}-{seeds[-1]}")
    for data in sets:
        start = time.process_time()
        gaps = ablation(data, routers, seeds, args.metric)
        print(f"\n== {data['label']}: share of the oracle's C0 gap closed, mean ± SE over {len(seeds)} seeds "
              f"({time.process_time() - start:.0f} CPU s)")
        print(f"{'features':12s} " + " ".join(f"{r:>22s}" for r in routers))
        for variant in dict.fromkeys(v for v, _ in gaps):
            cells = []
            for router in routers:
                values = [v for v in gaps[(variant, router)] if np.isfinite(v)]
                se = statistics.stdev(values) / len(values) ** 0.5 if len(values) > 1 else float("nan")
                drop = "" if variant == "all" else \
                    f" ({np.mean(gaps[('all', router)]) - np.mean(values):+.2f})"
                cells.append(f"{np.mean(values):6.2f} ± {se:4.2f}{drop}")
            print(f"{variant:12s} " + " ".join(f"{c:>22s}" for c in cells))
        print("(in brackets: the block's share, the drop in gap closed without it)")


if __name__ == "__main__":
    main()
