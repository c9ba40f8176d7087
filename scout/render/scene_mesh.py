"""Turn a trimesh into the pyrender mesh scout renders: texture or colours kept, else light grey; opaque, two-sided."""

from __future__ import annotations

import numpy as np
import pyrender
import trimesh
from trimesh.visual.material import SimpleMaterial

from scout.errors import InvalidInputError
from scout.render.normals import crease_normals

UNTEXTURED_ALBEDO = 0.7  # linear base colour of meshes without texture or colours (light grey)


def scene_mesh(mesh: trimesh.Trimesh) -> pyrender.Mesh:
    """pyrender mesh of ``mesh``: its texture or vertex/face colours, else flat light grey; opaque, two-sided."""
    if len(mesh.faces) == 0:
        raise InvalidInputError("cannot render a mesh with no faces; check the object's mesh file")
    kind = mesh.visual.kind if mesh.visual.defined else None
    if kind is None:
        grey = pyrender.MetallicRoughnessMaterial(baseColorFactor=(UNTEXTURED_ALBEDO,) * 3 + (1.0,),
                                                  metallicFactor=0.0, roughnessFactor=0.6)
        corners = np.asarray(mesh.vertices)[np.asarray(mesh.faces)].reshape(-1, 3)
        out = pyrender.Mesh([pyrender.Primitive(positions=corners, normals=crease_normals(mesh).reshape(-1, 3),
                                                material=grey, mode=pyrender.GLTF.TRIANGLES)])
    else:
        out = pyrender.Mesh.from_trimesh(mesh, smooth=kind != "face")
    plain_texture = kind == "texture" and isinstance(mesh.visual.material, SimpleMaterial)
    for primitive in out.primitives:
        material = primitive.material
        material.alphaMode = "OPAQUE"  # depth, mask and RGB must all show the same surface
        material.doubleSided = True  # scans with flipped or open patches must not show holes
        if plain_texture and material.baseColorTexture is not None:
            material.baseColorFactor = np.ones(4)  # OBJ/MTL: the texture shows its own colours, Kd is ignored
    # pyrender's Mesh.bounds uses np.infty (gone in numpy 2) and the shadow pass needs it: fill its cache
    out._bounds = np.array(mesh.bounds, dtype=float)
    return out
