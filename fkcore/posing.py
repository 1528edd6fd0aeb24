"""Posed meshes of a scene: every mesh part moved by its joints for the given
poses, the one place ``fk mesh`` and ``fk plot --mesh`` get them from.

Skinned parts follow linear (or dual-quaternion) blend skinning with morph
targets or blend shapes applied first, rigid parts their joint, static parts
their node (``fkcore.meshes.pose_part``). What is format-specific (where
the meshes are, their animated morph weights, the space each is skinned
in) comes from the scene's format, through ``fkcore.formats.base.Format``.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError


def scene_meshes(scene, allow_external_assets: bool = False, stand_ins: bool = True):
    """The scene's meshes (``fkcore.meshes.Mesh``) and notes on what was left
    out, from its format; InputError when a mesh's vertices are not finite.
    ``stand_ins``: a format that can draw bones when it has no meshes does."""
    from .formats import of
    from .meshes import require_finite

    found, notes = of(scene).mesh_parts(scene, allow_external_assets=allow_external_assets, stand_ins=stand_ins)
    parts = []
    for part in found:
        if not len(part.faces):        # nothing to draw, and no file holds an empty primitive
            notes.append(f"mesh {part.name!r}: skipped (no triangles)")
            continue
        require_finite(part.positions, f"mesh {part.name!r}: its vertices", frames=False)
        parts.append(part)
    return parts, notes


def mesh_parts(scene, allow_external_assets: bool = False):
    """``scene_meshes``, with stand-ins; InputError when there are none
    (saying why the first one left out was)."""
    parts, notes = scene_meshes(scene, allow_external_assets)
    if not parts:
        raise InputError("has no meshes to pose" + (f" ({notes[0]})" if notes else ""), scene.source)
    return parts, notes


def morph_weights(scene, parts, poses, animation=None) -> list:
    """Per part: animated morph (blend shape) weights (F, M), or None for the
    part's defaults; ``animation`` names the glTF animation sampled."""
    from .formats import of

    return of(scene).morph_weights(scene, parts, poses.times, animation)


def scene_space(scene, poses) -> np.ndarray | None:
    """(F, 4, 4): what takes skinned points into the scene's world space
    (USD: the first skeleton prim's world transform), or None (already
    there). ``mesh_spaces`` gives each part its own."""
    from .formats import of

    space = of(scene).scene_space(scene, poses.times)
    return None if space is None else np.broadcast_to(space, (poses.n_frames, 4, 4))


def mesh_spaces(scene, parts, poses) -> list:
    """Per part: (F, 4, 4) taking its skinned points into the scene's world
    space (USD: the world transform of the skeleton that skins it), or None."""
    from .formats import of

    fmt = of(scene)
    spaces = [fmt.mesh_space(scene, part, poses.times) for part in parts]
    return [None if s is None else np.broadcast_to(s, (poses.n_frames, 4, 4)) for s in spaces]


def pose_meshes(scene, parts, poses, world, animation=None) -> list[tuple]:
    """Per part: (positions (F, V, 3), normals (F, V, 3) or None) for the
    poses' F frames; ``world`` is ``fkcore.forward(scene.skeleton, poses)``.
    What posing allocates is counted against --max-elements first."""
    from .limits import check_posed_vertices
    from .meshes import pose_part

    check_posed_vertices(poses.n_frames, sum(len(p.positions) for p in parts), scene.source)
    morph = morph_weights(scene, parts, poses, animation)
    spaces = mesh_spaces(scene, parts, poses)
    return [pose_part(part, world, morph[k], spaces[k]) for k, part in enumerate(parts)]


def frame_meshes(parts, posed, frame: int) -> list:
    """The posed meshes of one frame: static ``Mesh``es in world space."""
    return [part.posed(positions[frame], None if normals is None else normals[frame])
            for part, (positions, normals) in zip(parts, posed)]
