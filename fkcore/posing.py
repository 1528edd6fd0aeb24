"""Posed meshes of a scene: every mesh part moved by its joints for the given
poses, the one place ``fk mesh`` and ``fk plot --mesh`` get them from.

Skinned parts follow linear (or dual-quaternion) blend skinning with morph
targets or blend shapes applied first, rigid parts their joint, static parts
their node (``fkcore.meshes.pose_part``); a USD skeleton's own world
transform places the result in stage space.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError


def mesh_parts(scene, allow_external_assets: bool = False):
    """The scene's mesh parts and notes on what was left out; InputError
    when it has none, or when a part's vertices are not finite."""
    if scene.format == "gltf":
        from .formats.gltf_meshes import mesh_parts as gltf_parts

        parts, notes = gltf_parts(scene)
    elif scene.format == "usd":
        from .formats.usd_meshes import mesh_parts as usd_parts

        parts, notes = usd_parts(scene)
    elif scene.format == "json":
        from .geometry import parts_for

        with np.errstate(over="ignore", invalid="ignore"):     # an overflow is reported below, once
            parts, notes = parts_for(scene, allow_external_assets=allow_external_assets), []
    else:
        parts, notes = [], []
    if not parts:
        raise InputError("has no meshes to pose", scene.source)
    from .meshes import require_finite

    for part in parts:
        require_finite(part.positions, f"mesh {part.name!r}: its vertices", frames=False)
    return parts, notes


def morph_weights(scene, parts, poses, animation=None) -> list:
    """Per part: animated morph (blend shape) weights (F, M), or None for the
    part's defaults; ``animation`` names the glTF animation sampled."""
    if scene.format == "usd":
        from .formats.usd_meshes import blend_shape_weights

        return [blend_shape_weights(scene, part, poses.times) for part in parts]
    out = [None] * len(parts)
    if scene.format != "gltf" or poses.times is None or not scene.animations:
        return out
    from .formats.gltf_meshes import morph_weight_tracks
    from .sampling import pick_animation

    tracks = morph_weight_tracks(scene, scene.animations.index(pick_animation(scene, animation)))
    for k, part in enumerate(parts):
        node = part.extras.get("node")
        if part.morph_positions is not None and node in tracks:
            out[k] = tracks[node].sample(poses.times)
    return out


def scene_space(scene, poses) -> np.ndarray | None:
    """(F, 4, 4): what takes skinned points into the scene's world space
    (USD: the skeleton prim's world transform), or None (already there)."""
    if scene.format != "usd":
        return None
    from .formats.usd_meshes import skel_to_world

    return np.broadcast_to(skel_to_world(scene, poses.times), (poses.n_frames, 4, 4))


def pose_meshes(scene, parts, poses, world, animation=None) -> list[tuple]:
    """Per part: (positions (F, V, 3), normals (F, V, 3) or None) for the
    poses' F frames; ``world`` is ``fkcore.forward(scene.skeleton, poses)``.
    What posing allocates is counted against --max-elements first."""
    from .limits import check_posed_vertices
    from .meshes import pose_part

    check_posed_vertices(poses.n_frames, sum(len(p.positions) for p in parts), scene.source)
    morph = morph_weights(scene, parts, poses, animation)
    space = scene_space(scene, poses)
    return [pose_part(part, world, morph[k], space) for k, part in enumerate(parts)]
