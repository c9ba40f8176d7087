"""`scout route`: the robot's question for one image, answered by a trained router artifact."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Optional

import typer

from cli.context import console

app = typer.Typer()


@app.command()
def route(image: Path = typer.Argument(..., help="The robot's image (PNG/JPEG)."),
          router: Path = typer.Option(..., "--router", help="A router artifact directory."),
          cost: Optional[str] = typer.Option(None, help="Weights of named costs, e.g. latency_s=0.01,memory_gb=0.1."),
          budget: Optional[str] = typer.Option(None, help="Hard budgets, e.g. gpu_memory_gb<=16."),
          add_scanner: Optional[list[str]] = typer.Option(None, "--add-scanner",
                                                          help="name=score[,cost]: an extra view-invariant option."),
          mask: Optional[Path] = typer.Option(None, help="Object mask PNG (else estimated from the background)."),
          depth: Optional[Path] = typer.Option(None, help="Depth map: 16-bit PNG in millimetres or .npy in metres."),
          elevation: Optional[float] = typer.Option(None, help="Camera elevation in degrees, when known."),
          as_json: bool = typer.Option(False, "--json", help="Print the decision as JSON.")) -> None:
    """Choose the model for one image under a cost vector, with a trained router; give it every input it was
    trained with (the router says which are missing)."""
    from scout.features.inputs import load_depth, load_mask
    from scout.routing import load
    from scout.routing.scanner_option import parse_extra_scanners

    scanners = parse_extra_scanners(add_scanner)
    decision = load(router).route(str(image), costs=cost, budgets=budget, mask=load_mask(mask) if mask else None,
                                  depth=load_depth(depth) if depth else None, camera_elevation=elevation,
                                  extra_scanners=scanners)
    if as_json:
        sys.stdout.write(json.dumps({"model": decision.model, "index": decision.index, "utilities": decision.utilities,
                                     "costs_applied": {k: (None if v == float("inf") else v)
                                                       for k, v in decision.costs_applied.items()}}, indent=1) + "\n")
        return
    console.print(f"model: [bold]{decision.model}[/bold]")
    for name, u in decision.utilities.items():
        console.print(f"  {name:>18}  utility {u:+.4f}  cost {decision.costs_applied[name]:g}")
