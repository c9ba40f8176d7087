"""The per-object grasp figure of the paper's appendix (matplotlib, offline): input view, the reconstructions with
SCOUT's choices boxed, grasps on the chosen reconstruction, the same grasps on the ground truth (colliding red)."""

from __future__ import annotations

import io

import numpy as np
import trimesh

MAX_FACES = 2500   # faces drawn per mesh (open3d's quadric decimation): enough to read the shape, fast to draw
MAX_GRASPS = 25    # grippers drawn per panel
CHOSEN_COLOURS = {"novel_object": "#1a9641", "novel_view": "#2b83ba"}


def _faces(mesh: trimesh.Trimesh) -> np.ndarray:
    """(faces, 3, 3) triangles to draw: the mesh, decimated to at most MAX_FACES."""
    if len(mesh.faces) > MAX_FACES:
        import open3d as o3d

        dense = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.asarray(mesh.vertices, np.float64)),
                                          o3d.utility.Vector3iVector(np.asarray(mesh.faces, np.int32)))
        small = dense.simplify_quadric_decimation(MAX_FACES)
        return np.asarray(small.vertices)[np.asarray(small.triangles)]
    return np.asarray(mesh.vertices)[np.asarray(mesh.faces)]


def _draw_mesh(ax, mesh: trimesh.Trimesh, bounds: np.ndarray, colour: str = "#bbbbbb") -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    tri = _faces(mesh)
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    shade = 0.45 + 0.55 * np.abs(normals @ np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8]))
    base = np.array(_rgb(colour))
    ax.add_collection3d(Poly3DCollection(tri, facecolors=np.clip(shade[:, None] * base, 0, 1), linewidths=0))
    _frame(ax, bounds)


def _rgb(colour: str) -> tuple[float, float, float]:
    from matplotlib.colors import to_rgb

    return to_rgb(colour)


def _frame(ax, bounds: np.ndarray) -> None:
    centre, half = bounds.mean(axis=0), (bounds[1] - bounds[0]).max() / 2 * 1.1
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre):
        setter(c - half, c + half)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=25, azim=-60)
    ax.set_axis_off()


def gripper_lines(pose: np.ndarray, opening: float, depth: float = 0.04, stem: float = 0.03) -> np.ndarray:
    """(segments, 2, 3) world lines of a schematic parallel-jaw gripper: two fingers, the palm bar, the stem."""
    o = opening / 2
    local = np.array([[[-o, 0, -depth], [o, 0, -depth]], [[-o, 0, -depth], [-o, 0, 0.01]],
                      [[o, 0, -depth], [o, 0, 0.01]], [[0, 0, -depth], [0, 0, -depth - stem]]])
    return local @ pose[:3, :3].T + pose[:3, 3]


def _draw_grasps(ax, poses: np.ndarray, openings: np.ndarray, colours: list[str]) -> None:
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    lines = [seg for pose, o in zip(poses[:MAX_GRASPS], openings) for seg in gripper_lines(pose, o)]
    if not lines:  # no grasp planned (e.g. an object wider than the stroke everywhere): the mesh alone
        return
    ax.add_collection3d(Line3DCollection(lines, colors=[c for c in colours[:MAX_GRASPS] for _ in range(4)],
                                         linewidths=1.2))


def draw_object_figure(name: str, image: np.ndarray | None, placed: dict[str, trimesh.Trimesh | None],
                       truth: trimesh.Trimesh, chosen: dict[str, str], plan_on: str | None, poses: np.ndarray,
                       openings: np.ndarray, colliding: np.ndarray) -> bytes:
    """PNG bytes of one object's row of panels (see the module docstring); every mesh in the truth's world frame."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    models = list(placed)
    panels = 1 + len(models) + 2
    fig = plt.figure(figsize=(2.4 * panels, 2.8), dpi=100)
    ax = fig.add_subplot(1, panels, 1)
    if image is not None:
        ax.imshow(image)
    ax.set_title("input view", fontsize=9)
    ax.set_axis_off()
    bounds = np.array([truth.bounds[0], truth.bounds[1]])
    for i, model in enumerate(models, start=2):
        ax = fig.add_subplot(1, panels, i, projection="3d")
        marks = [s for s, m in chosen.items() if m == model]
        if placed[model] is not None:
            _draw_mesh(ax, placed[model], bounds)
        else:
            _frame(ax, bounds)
            ax.text2D(0.5, 0.5, "no usable\nreconstruction", ha="center", transform=ax.transAxes, fontsize=8)
        label = model + "".join(f"\n[{s.replace('_', ' ')}]" for s in sorted(marks))
        ax.set_title(label, fontsize=8, color=CHOSEN_COLOURS[sorted(marks)[0]] if marks else "black")
        if marks:
            ax.patch.set_edgecolor(CHOSEN_COLOURS[sorted(marks)[0]])
            ax.patch.set_linewidth(3)
    free = ["#1a9641" if not c else "#d7191c" for c in colliding]
    ax = fig.add_subplot(1, panels, panels - 1, projection="3d")
    if plan_on is not None and placed.get(plan_on) is not None:
        _draw_mesh(ax, placed[plan_on], bounds)
    else:
        _frame(ax, bounds)
    _draw_grasps(ax, poses, openings, ["#555555"] * len(poses))
    ax.set_title(f"{len(poses)} grasps on {plan_on or '-'}", fontsize=8)
    ax = fig.add_subplot(1, panels, panels, projection="3d")
    _draw_mesh(ax, truth, bounds)
    _draw_grasps(ax, poses, openings, free)
    ax.set_title(f"on ground truth: {int(np.count_nonzero(colliding))}/{len(poses)} collide", fontsize=8)
    fig.suptitle(name, fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.9))
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()
