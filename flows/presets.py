"""Named pipeline configurations: `scout demo` (sized for a laptop) and `scout benchmark-data` (the full set)."""

from __future__ import annotations

from flows.evaluate import ALL_ROUTERS
from flows.pipeline import PipelineConfig

# Four of gso15's fifteen viewpoints, one per elevation band and spread in azimuth, so a router sees the same
# object from views that favour different models (two views left kNN no better than the input-agnostic router).
DEMO_PROTOCOL = "custom:35@30;45@210;60@120;75@30"

# The benchmark's composition (`benchmarks/estimate_benchmark.py` pilots it and writes its measured cost):
# the 48 built-in objects on gso15, the 78 ycb-pip scans on gso15 and ycb13, both lightings.
BENCHMARK_BUILTIN_OBJECTS = 48
BENCHMARK_PROTOCOLS = {"builtin": ["gso15"], "ycb-pip": ["gso15", "ycb13"]}


DEMO_LEAVES_OUT = ("photogrammetry", "convex-hull", "inflate")  # registered models the demo does not run (prefixes)


def demo_config() -> PipelineConfig:
    """The main job on the built-in dataset (README: what the demo runs)."""
    from scout.reconstruct.registry import list_models

    # Photogrammetry needs a textured object and costs ~15-25 s CPU per object and configuration, more than
    # the rest of the demo's per-object work together; the demo leaves it out (scout pipeline runs it).
    # convex-hull and inflate each add the demo's 88 views' reconstructions and their scoring (about a seventh
    # more work each) to a demo already near its 10-minute budget, and the built-in set is complementary
    # without them (README "Model pool"): scout pipeline and benchmark-data run them.
    models = [s.name for s in list_models() if not s.name.startswith(DEMO_LEAVES_OUT)]
    return PipelineConfig(
        datasets=[{"source": "builtin", "objects": 20}, {"source": "ycb-pip", "limit": 2}],
        protocols=[DEMO_PROTOCOL], lightings=["flash"], size=128, models=models, eval_metrics=["dcd"],
        routers=list(ALL_ROUTERS), seeds=list(range(50, 55)))


def benchmark_config(size: int = 256, seeds: list[int] | None = None, eval_metrics: list[str] | None = None,
                     builtin_objects: int = BENCHMARK_BUILTIN_OBJECTS, ycb_limit: int | None = None) -> PipelineConfig:
    """The full benchmark warehouse: 48 builtin objects on gso15 and the 78 ycb-pip scans on gso15 and ycb13,
    flash and surround, the whole pool, all seven metrics, every router on the paper's seeds (50-199 unless given).
    ``builtin_objects`` / ``ycb_limit`` shrink it (a pilot of the same composition)."""
    datasets = [{"source": "builtin", "objects": builtin_objects, "protocols": BENCHMARK_PROTOCOLS["builtin"]},
                {"source": "ycb-pip", "limit": ycb_limit, "protocols": BENCHMARK_PROTOCOLS["ycb-pip"]}]
    return PipelineConfig(datasets=datasets, protocols=BENCHMARK_PROTOCOLS["ycb-pip"], lightings=["flash", "surround"],
                          size=size, eval_metrics=eval_metrics or ["dcd", "cd_l1", "iou"], routers=list(ALL_ROUTERS),
                          seeds=seeds if seeds is not None else list(range(50, 200)))
