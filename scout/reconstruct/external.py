"""Models that run as an external command per view, described by a TOML recipe (``deploy/models/*.toml``).

A recipe names the model, its declared costs and resources, and the command as an argument list (never a
shell string). Placeholders in the arguments are replaced per call:

    {image}   the view's RGB image (PNG)           {depth}   its z-depth map in metres (.npy, float32)
    {mask}    its object mask (PNG, 0/255)          {camera}  JSON with K, cam_to_world (OpenCV), width, height
    {out}     where the command must write a mesh  {workdir} the call's private temporary directory
    {seed}    the call's integer seed               {env:NAME} the environment variable NAME (must be set)
    {recipe_dir} the folder of the recipe file      {python}  the interpreter scout runs in (sys.executable)

``{{`` and ``}}`` stand for literal braces. ``cwd``, ``env`` values and ``requires`` (files that must
exist, such as weights) take ``{env:NAME}`` and ``{recipe_dir}`` only; ``output`` (default
``{workdir}/mesh.ply``) takes those and ``{workdir}`` and says where the command leaves its mesh, for tools
whose output path is fixed by their own layout. The command runs with the recipe's ``env`` added to this
process's environment, in its own process group (killed whole at the timeout), without a shell; its output is
drained and only its tail kept (a flood fills neither a disk nor memory).

A recipe's identity is its content: the model version is the recipe's ``version`` plus the first 12 hex digits
of the sha256 of its parsed content (comments and layout aside), so an edited recipe is a new model version.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import tomllib
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from scout.errors import InvalidInputError, MissingResourceError
from scout.ids import check_model_name
from scout.reconstruct.contract import (ModelKind, ModelSpec, ModelTimeoutError, ReconstructionError, ViewInput,
                                        ViewpointModel)
from scout.reconstruct.mesh_checks import InvalidMeshError, check_face_count, check_output_mesh
from scout.reconstruct.output_tail import OutputTail

VIEW_PLACEHOLDERS = {"image": ("rgb",), "depth": ("depth",), "mask": ("mask",), "camera": ("K", "cam_to_world"),
                     "out": (), "workdir": (), "seed": ()}
COMMAND_PLACEHOLDERS = (*VIEW_PLACEHOLDERS, "recipe_dir", "python")
RECIPES_ENV = "SCOUT_MODEL_RECIPES"  # os.pathsep-separated recipe files or folders the registry loads
TIMEOUT_GRACE_S = 15.0  # the spec's limit exceeds the recipe's, so the adapter kills its command group first
VERSION_HASH_CHARS = 12
_TOKEN = re.compile(r"\{\{|\}\}|\{([^{}]*)\}|[{}]")


class RecipeError(InvalidInputError):
    """A model recipe file is unreadable or does not describe a runnable external model."""


class RecipeChangedError(RecipeError):
    """A registered recipe's file no longer has the content (sha256) it was registered with."""


def placeholders(template: str) -> list[str]:
    """The placeholder names in ``template`` (``env:NAME`` kept whole); a stray brace raises ValueError."""
    names = []
    for match in _TOKEN.finditer(template):
        token = match.group(0)
        if token in ("{{", "}}"):
            continue
        if match.group(1) is None:
            raise ValueError(f"stray {token!r} in {template!r}; write {{{{ or }}}} for a literal brace")
        names.append(match.group(1))
    return names


def _check_placeholders(template: str, allowed: Iterable[str]) -> str:
    allowed = set(allowed)
    for name in placeholders(template):
        if name.startswith("env:"):
            if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name[4:]):
                raise ValueError(f"{{{name}}} in {template!r} is not a valid environment variable name")
        elif name not in allowed:
            raise ValueError(f"unknown placeholder {{{name}}} in {template!r}; allowed here: "
                             f"{sorted('{' + a + '}' for a in allowed) + ['{env:NAME}']}")
    return template


def substitute(template: str, values: Mapping[str, str], environ: Mapping[str, str], where: str) -> str:
    """``template`` with its placeholders replaced; an unset ``{env:NAME}`` raises MissingResourceError."""
    def replace(match: re.Match[str]) -> str:
        token, name = match.group(0), match.group(1)
        if token in ("{{", "}}"):
            return token[0]
        if name.startswith("env:"):
            if name[4:] not in environ:
                raise MissingResourceError(f"{where} needs environment variable {name[4:]} (used as {token}); "
                                           f"set it to the right path before running this model")
            return environ[name[4:]]
        return values[name]
    return _TOKEN.sub(replace, template)


class Recipe(BaseModel):
    """A validated model recipe; ``source`` is the file it came from, for error messages."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(min_length=1)
    version: str = Field(min_length=1)
    kind: ModelKind = ModelKind.VIEWPOINT_DEPENDENT
    description: str = ""
    command: tuple[str, ...]
    output: str = "{workdir}/mesh.ply"
    cwd: str | None = None
    env: dict[str, str] = Field(default_factory=dict)
    timeout_s: float = Field(default=600.0, gt=0)
    declared_costs: dict[str, float] = Field(default_factory=dict)
    resources: dict[str, float] = Field(default_factory=dict)
    requires: tuple[str, ...] = ()
    source: str = "<memory>"
    sha256: str = ""  # of the parsed content (set by load_recipe); part of the model version

    @field_validator("name")
    @classmethod
    def _safe_name(cls, value: str) -> str:
        return check_model_name(value)

    @field_validator("kind")
    @classmethod
    def _per_view(cls, value: ModelKind) -> ModelKind:
        if value is not ModelKind.VIEWPOINT_DEPENDENT:
            raise ValueError("external recipes run one command per view, so kind must be 'viewpoint_dependent'")
        return value

    @field_validator("command", mode="before")
    @classmethod
    def _argument_list(cls, value: object) -> object:
        if isinstance(value, str):
            raise ValueError("must be a list of arguments, e.g. [\"python\", \"run.py\", \"{image}\"], not a "
                             "shell string (commands never run through a shell)")
        if isinstance(value, (list, tuple)) and not value:
            raise ValueError("must name at least the program to run")
        return value

    @field_validator("command")
    @classmethod
    def _command_placeholders(cls, value: tuple[str, ...]) -> tuple[str, ...]:
        return tuple(_check_placeholders(arg, COMMAND_PLACEHOLDERS) for arg in value)

    @field_validator("output")
    @classmethod
    def _output_placeholders(cls, value: str) -> str:
        return _check_placeholders(value, ("workdir", "recipe_dir"))

    @field_validator("cwd")
    @classmethod
    def _cwd_placeholders(cls, value: str | None) -> str | None:
        return None if value is None else _check_placeholders(value, ("recipe_dir",))

    @field_validator("env")
    @classmethod
    def _env_placeholders(cls, value: dict[str, str]) -> dict[str, str]:
        return {key: _check_placeholders(item, ("recipe_dir",)) for key, item in value.items()}

    @field_validator("requires")
    @classmethod
    def _requires_placeholders(cls, value: tuple[str, ...]) -> tuple[str, ...]:
        return tuple(_check_placeholders(item, ("recipe_dir",)) for item in value)

    @model_validator(mode="after")
    def _writes_somewhere(self) -> "Recipe":
        uses = {name for arg in self.command for name in placeholders(arg)}
        if not uses & {"out", "workdir"}:
            raise ValueError("the command must receive {out} (or {workdir}, with 'output' saying where the "
                             "mesh appears under it), otherwise it cannot tell where to write its mesh")
        return self

    def inputs(self) -> tuple[str, ...]:
        """The ViewInput fields the command reads, from the placeholders it uses."""
        uses = {name for arg in self.command for name in placeholders(arg)}
        return tuple(dict.fromkeys(field for name in VIEW_PLACEHOLDERS if name in uses
                                   for field in VIEW_PLACEHOLDERS[name]))

    def model_version(self) -> str:
        """The recipe's version plus its content hash: editing the recipe makes a new model version."""
        return f"{self.version}+{self.sha256[:VERSION_HASH_CHARS]}" if self.sha256 else self.version

    def recipe_dir(self) -> str:
        return str(Path(self.source).resolve().parent) if self.source != "<memory>" else os.getcwd()

    def spec(self) -> ModelSpec:
        return ModelSpec(name=self.name, version=self.model_version(), kind=self.kind, inputs=self.inputs(),
                         declared_costs=dict(self.declared_costs), resources=dict(self.resources),
                         timeout_s=self.timeout_s + TIMEOUT_GRACE_S, description=self.description)


def _field_errors(exc: ValidationError) -> str:
    return "; ".join(f"field '{'.'.join(str(p) for p in err['loc']) or '(top level)'}': {err['msg']}"
                     for err in exc.errors())


def content_sha256(data: dict) -> str:
    """sha256 of a recipe's parsed content in canonical JSON (comments and layout do not count)."""
    return hashlib.sha256(json.dumps(data, sort_keys=True, ensure_ascii=False).encode()).hexdigest()


def load_recipe(path: str | Path, expected_sha256: str | None = None) -> Recipe:
    """Read and validate one recipe file; every problem raises RecipeError naming the file and field. With
    ``expected_sha256`` (what a warehouse or a planned cell recorded), a changed file raises RecipeChangedError."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        moved = " (it was registered there: it moved or was deleted)" if expected_sha256 else ""
        raise RecipeError(f"model recipe {path} does not exist{moved}; put it back, register it where it is now "
                          f"(`scout models add --recipe NEW_PATH`) or `scout models remove` the model") from exc
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise RecipeError(f"model recipe {path} is not readable TOML: {exc}") from exc
    for reserved in ("source", "sha256"):
        if reserved in data:
            raise RecipeError(f"model recipe {path}: field '{reserved}' is reserved (scout records the file and "
                              f"its content hash itself)")
    sha = content_sha256(data)
    if expected_sha256 is not None and sha != expected_sha256:
        raise RecipeChangedError(
            f"model recipe {path} changed since it was registered (sha256 {expected_sha256[:12]}, now {sha[:12]}); "
            f"to run the new content as a new model version, register it again (`scout models add --recipe "
            f"{path}`), or restore the file")
    try:
        return Recipe(**data, source=str(path), sha256=sha)
    except ValidationError as exc:
        raise RecipeError(f"model recipe {path}: {_field_errors(exc)}") from exc


def write_view_files(view: ViewInput, workdir: Path) -> dict[str, str]:
    """Write a view's inputs as files under ``workdir``; the placeholder values naming them."""
    rgb = view.rgb[..., :3]
    if rgb.dtype != np.uint8:
        rgb = np.clip(np.round(np.asarray(rgb, float) * 255.0), 0, 255).astype(np.uint8)
    paths = {"image": workdir / "image.png", "camera": workdir / "camera.json"}
    Image.fromarray(rgb).save(paths["image"])
    paths["camera"].write_text(json.dumps({"K": view.K.tolist(), "cam_to_world": view.cam_to_world.tolist(),
                                           "width": view.width, "height": view.height,
                                           "convention": "opencv", "depth_units": "m"}))
    if view.depth is not None:
        paths["depth"] = workdir / "depth.npy"
        np.save(paths["depth"], view.depth.astype(np.float32), allow_pickle=False)
    if view.mask is not None:
        paths["mask"] = workdir / "mask.png"
        Image.fromarray(view.mask.astype(np.uint8) * 255).save(paths["mask"])
    return {key: str(value) for key, value in paths.items()}


def read_view_files(image: str | Path, camera: str | Path, depth: str | Path | None = None,
                    mask: str | Path | None = None) -> ViewInput:
    """The ViewInput that ``write_view_files`` wrote (the other end of the exchange, for commands in Python)."""
    try:
        rgb = np.asarray(Image.open(image).convert("RGB"))
        cam = json.loads(Path(camera).read_text())
        K, cam_to_world = np.asarray(cam["K"], float), np.asarray(cam["cam_to_world"], float)
        depth_map = None if depth is None else np.load(depth, allow_pickle=False)
        mask_map = None if mask is None else np.asarray(Image.open(mask).convert("L")) > 127
    except FileNotFoundError as exc:
        raise MissingResourceError(f"view file {exc.filename} does not exist") from exc
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InvalidInputError(f"cannot read view files (image {image}, camera {camera}, depth {depth}, "
                                f"mask {mask}): {type(exc).__name__}: {exc}") from exc
    return ViewInput(rgb=rgb, K=K, cam_to_world=cam_to_world, depth=depth_map, mask=mask_map)


class ExternalModel(ViewpointModel):
    """A viewpoint-dependent model run as one external command per view, as its recipe describes."""

    def __init__(self, recipe: Recipe) -> None:
        self.recipe = recipe
        self.spec = recipe.spec()

    def _where(self, field: str) -> str:
        return f"model recipe {self.recipe.source}, field '{field}',"

    def _fixed_values(self) -> dict[str, str]:
        """Placeholder values that do not change per call."""
        return {"recipe_dir": self.recipe.recipe_dir(), "python": sys.executable}

    def missing_requirements(self, environ: Mapping[str, str] | None = None) -> list[str]:
        """What keeps the model from running: unset variables its ``requires`` name, then absent files."""
        environ = os.environ if environ is None else environ
        unset = sorted({name[4:] for item in self.recipe.requires for name in placeholders(item)
                        if name.startswith("env:") and name[4:] not in environ})
        if unset:
            return [f"environment variable {name} is not set" for name in unset]
        paths = [substitute(item, self._fixed_values(), environ, self._where("requires"))
                 for item in self.recipe.requires]
        return [f"{path} does not exist" for path in paths if not Path(path).exists()]

    def reconstruct(self, view: ViewInput, seed: int = 0) -> trimesh.Trimesh:
        """Run the command on ``view`` and load the mesh it writes; its failures raise ReconstructionError."""
        missing = self.missing_requirements()
        if missing:
            raise MissingResourceError(f"model {self.spec.name!r} (recipe {self.recipe.source}) cannot run: "
                                       f"{'; '.join(missing)}; install its weights and set the variables its "
                                       f"recipe names")
        view.require(self.spec.name, *(n for n in ("depth", "mask") if n in self.spec.inputs))
        environ = dict(os.environ)
        with tempfile.TemporaryDirectory(prefix=f"scout-{self.spec.name}-") as tmp:
            workdir = Path(tmp)
            fixed = self._fixed_values()
            values = {"workdir": str(workdir), "seed": str(int(seed)), **fixed, **write_view_files(view, workdir)}
            values["out"] = substitute(self.recipe.output, values, environ, self._where("output"))
            argv = [substitute(arg, values, environ, self._where("command")) for arg in self.recipe.command]
            env = {**environ, **{key: substitute(value, fixed, environ, self._where(f"env.{key}"))
                                 for key, value in self.recipe.env.items()}}
            cwd = (None if self.recipe.cwd is None
                   else substitute(self.recipe.cwd, fixed, environ, self._where("cwd")))
            self._run(argv, cwd, env)
            return self._load_output(Path(values["out"]))

    def _run(self, argv: list[str], cwd: str | None, env: dict[str, str]) -> None:
        name, limit = self.spec.name, self.recipe.timeout_s
        try:
            process = subprocess.Popen(argv, cwd=cwd, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                       stderr=subprocess.STDOUT, process_group=0)
        except FileNotFoundError as exc:
            raise MissingResourceError(f"model {name!r} (recipe {self.recipe.source}): cannot start "
                                       f"{argv[0]!r} in cwd {cwd or os.getcwd()}: {exc.strerror}") from exc
        except OSError as exc:
            raise ReconstructionError(f"model {name!r}: cannot start {argv[0]!r}: {exc}") from exc
        output = OutputTail(process.stdout, name=f"{name}-output")
        try:
            code = process.wait(timeout=limit)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)  # the command's whole group: it may have started helpers
            process.wait()
            output.join()
            raise ModelTimeoutError(f"model {name!r} timed out after {limit:g} s and was killed; "
                                      f"output tail: {output.text()}") from None
        output.join()
        process.stdout.close()
        if code != 0:
            how = f"was killed by signal {signal.Signals(-code).name}" if code < 0 else f"exited with code {code}"
            raise ReconstructionError(f"model {name!r} command {how}; output tail: {output.text()}")

    def _load_output(self, path: Path) -> trimesh.Trimesh:
        from scout.catalog.mesh_io import read_mesh_file

        name = self.spec.name
        if not path.is_file():
            raise ReconstructionError(f"model {name!r} exited cleanly but wrote no mesh at {path.name} "
                                      f"(recipe {self.recipe.source}, field 'output')")
        try:
            check_face_count(ply_face_count(path))
            mesh = read_mesh_file(path)
            return check_output_mesh(mesh)
        except (InvalidInputError, MissingResourceError, InvalidMeshError) as exc:
            raise ReconstructionError(f"model {name!r} wrote an unusable mesh {path.name}: {exc}") from exc


def ply_face_count(path: Path) -> int:
    """The face count a PLY header announces (0 for other formats or an unreadable header), read before loading
    so that a huge mesh is refused without spending its memory."""
    if path.suffix.lower() != ".ply":
        return 0
    with open(path, "rb") as handle:
        header = handle.read(4096)
    for line in header.split(b"\n"):
        parts = line.split()
        if parts[:2] == [b"element", b"face"] and len(parts) == 3 and parts[2].isdigit():
            return int(parts[2])
        if parts[:1] == [b"end_header"]:
            break
    return 0


def recipe_model(path: str | Path) -> ExternalModel:
    """The external model one recipe file describes."""
    return ExternalModel(load_recipe(path))


def recipe_paths(locations: Iterable[str | Path]) -> list[Path]:
    """Recipe files at ``locations`` (files, or folders whose ``*.toml`` files are taken), sorted per folder."""
    found: list[Path] = []
    for location in map(Path, locations):
        found.extend(sorted(location.glob("*.toml")) if location.is_dir() else [location])
    return found


def recipe_env_paths() -> list[Path]:
    """The recipe files ``$SCOUT_MODEL_RECIPES`` lists (files or folders; none if unset); a listed path that
    does not exist raises RecipeError naming it."""
    locations = [Path(item) for item in os.environ.get(RECIPES_ENV, "").split(os.pathsep) if item]
    missing = [str(p) for p in locations if not p.exists()]
    if missing:
        raise RecipeError(f"${RECIPES_ENV} lists {missing}, which do not exist; fix the variable")
    return recipe_paths(locations)
