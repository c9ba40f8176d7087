"""The external-model adapter's overhead, and the reconstruct stage's scaling with workers.

1. Overhead per view: the example external program (deploy/models/examples/depth-poisson.toml, a standalone
   script run by its own interpreter) through the adapter (write the view's files, start the command, load and
   validate its mesh), against the same reconstruction called in-process (its `reconstruct` function, imported
   once), on the same rendered views in one run. Broken down: file hand-off, a bare interpreter's start, the
   program's imports (numpy, Pillow, open3d), loading + validating the mesh. Also the call through the isolated
   model process, as the pipeline makes it.
2. The reconstruct stage with 1 and 2 local Dask workers on copies of one warehouse: cells/min, where each
   worker keeps one model process for all its batches.

    PYOPENGL_PLATFORM=egl .venv/bin/python benchmarks/bench_external.py [--quick] [--views 8] [--objects 8]
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RECIPE = REPO / "deploy" / "models" / "examples" / "depth-poisson.toml"
SCRIPT = RECIPE.with_name("depth_poisson.py")
STAGE_MODELS = ["support-extrude", "superquadric", "depth-poisson"]


def timed(fn, *args, **kwargs) -> tuple[float, object]:
    start = time.perf_counter()
    out = fn(*args, **kwargs)
    return time.perf_counter() - start, out


def median_ms(values: list[float]) -> str:
    return f"{1000 * statistics.median(values):7.0f} ms"


def render_views(n: int, size: int) -> list:
    from scout.catalog.builtin import generate_builtin
    from scout.reconstruct.contract import ViewInput
    from scout.render.backend import ObjectRenderer

    views = []
    for obj in generate_builtin(n):
        with ObjectRenderer(obj.mesh, size, size) as renderer:
            camera = renderer.camera_for(45.0, 30.0)
            rgb, depth, mask = renderer.render_camera(camera, "flash")
        views.append(ViewInput(rgb=rgb, K=camera.K, cam_to_world=camera.cam_to_world, depth=depth, mask=mask))
    return views


def overhead(views: list, repeats: int) -> None:
    from scout.catalog.mesh_io import read_mesh_file
    from scout.reconstruct.external import recipe_model, write_view_files
    from scout.reconstruct.mesh_checks import check_output_mesh
    from scout.reconstruct.registry import register_recipe
    from scout.reconstruct.runner import IsolatedModelWorker

    spec = importlib.util.spec_from_file_location("depth_poisson", SCRIPT)
    program = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(program)
    model = recipe_model(RECIPE)
    register_recipe(RECIPE)
    inproc, external, isolated, handoff, load = [], [], [], [], []
    with tempfile.TemporaryDirectory() as tmp, IsolatedModelWorker(threads=1) as worker:
        worker.run(model.spec.name, views[0], Path(tmp) / "warm.ply")  # the model process's start-up, once
        for _ in range(repeats):
            for i, view in enumerate(views):
                inproc.append(timed(program.reconstruct, view.depth, view.mask, view.K, view.cam_to_world)[0])
                external.append(timed(model.reconstruct, view)[0])
                isolated.append(timed(worker.run, model.spec.name, view, Path(tmp) / f"{i}.ply")[0])
                folder = Path(tmp) / f"v{i}"
                folder.mkdir(exist_ok=True)
                handoff.append(timed(write_view_files, view, folder)[0])
                load.append(timed(lambda p: check_output_mesh(read_mesh_file(p)), Path(tmp) / f"{i}.ply")[0])
    bare = [timed(subprocess.run, [sys.executable, "-I", "-c", "pass"], check=True)[0] for _ in range(5)]
    imports = [timed(subprocess.run, [sys.executable, "-I", "-c", "import numpy, PIL.Image, open3d"], check=True)[0]
               for _ in range(5)]
    over = statistics.median(external) - statistics.median(inproc)
    adapter_only = statistics.median(handoff) + statistics.median(bare) + statistics.median(load)
    print(f"\n1. adapter overhead, {len(views)} views x {repeats}, median per view (load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    print(f"   in-process reconstruct()            {median_ms(inproc)}")
    print(f"   through the adapter (ExternalModel)  {median_ms(external)}")
    print(f"   through the isolated model process   {median_ms(isolated)}  (what the pipeline runs)")
    print(f"   overhead = adapter - in-process      {1000 * over:7.0f} ms  (target < 300 ms)")
    print(f"     file hand-off (write_view_files)   {median_ms(handoff)}")
    print(f"     bare interpreter start (-I)        {median_ms(bare)}")
    print(f"     + the program's imports            {median_ms([i - statistics.median(bare) for i in imports])}"
          f"  (numpy, Pillow, open3d: the program's own start, not the adapter's)")
    print(f"     mesh load + validation             {median_ms(load)}")
    print(f"   the adapter's own share (hand-off + start + load) {1000 * adapter_only:5.0f} ms")


def stage_scaling(objects: int, views: str, size: int) -> None:
    from flows.catalog import add_dataset
    from flows.environment import prefect_api
    from flows.generate import generate_flow
    from flows.pool import model_rows
    from flows.reconstruct import reconstruct_flow
    from flows.run import run_flow
    from scout.reconstruct.registry import register_recipe
    from warehouse import Warehouse

    with tempfile.TemporaryDirectory(prefix="scout-bench-external-") as tmp, prefect_api(Path(tmp) / "api"):
        base = Path(tmp) / "base"
        wh = Warehouse(base)
        add_dataset(wh, "builtin", objects=objects)
        run_flow(generate_flow, base, None, 2, protocols=[views], lightings=["flash"], width=size, height=size)
        wh.insert("models", model_rows([register_recipe(RECIPE)], added=True))
        rates = {}
        for workers in (1, 2):
            copy = Path(tmp) / f"w{workers}"
            shutil.copytree(base, copy, ignore=shutil.ignore_patterns("prefect"))
            summary = run_flow(reconstruct_flow, copy, None, workers, models=STAGE_MODELS)
            if summary["failures"] or summary["failed"]:
                raise SystemExit(f"{workers} workers: {summary['failed']} failed: {summary['failures'][:3]}")
            rates[workers] = 60 * summary["computed"] / summary["seconds"]
            print(f"   {workers} worker{'s' if workers > 1 else ' '}  {summary['computed']} cells in "
                  f"{summary['seconds']:6.1f} s  {rates[workers]:6.1f} cells/min")
        print(f"   1 -> 2 workers x{rates[2] / rates[1]:.2f} (target >= 1.7; load average {os.getloadavg()[0]:.1f})")


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a run of about a minute")
    parser.add_argument("--views", type=int, default=8, help="views for the overhead")
    parser.add_argument("--objects", type=int, default=8, help="built-in objects for the stage")
    args = parser.parse_args(argv)
    n_views, repeats, objects = (3, 1, 3) if args.quick else (args.views, 3, args.objects)
    overhead(render_views(n_views, 128), repeats)
    print(f"\n2. reconstruct stage, {objects} built-in objects x "
          f"{1 if args.quick else 3} views x {len(STAGE_MODELS)} models ({', '.join(STAGE_MODELS)}), 96^2")
    stage_scaling(objects, "custom:45@30" if args.quick else "custom:35@30;60@120;85@210", 96)


if __name__ == "__main__":
    main(sys.argv[1:])
