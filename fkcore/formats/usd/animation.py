"""A stage's SkelAnimations as one ``Animation`` of the scene's skeleton.

UsdSkel poses a Skeleton in its own space and the Skeleton prim's world
transform (its xform ops and its ancestors', possibly animated) takes it
to the stage's world; fk folds that transform into the skeleton's roots.
With several skeletons each root carries its own skeleton's transform, so
``fkcore.animation.Animation``'s one ``roots_to_world`` for all roots
becomes one per group of roots here.
"""

from __future__ import annotations

import numpy as np

from ...animation import Animation


class UsdAnimation(Animation):
    """``Animation`` whose roots are moved to world space per skeleton.

    root_spaces : [(root joints, times -> (F, 4, 4))]: each skeleton's
        roots and its world transform; skeletons whose transform is the
        identity at every time are left out.
    rest_local : (J, 4, 4) rest transforms, in each skeleton's own space
        (for roots the animation leaves at rest); their components
        (``rest_trs``) are decomposed when first needed: an animation of
        every component of every joint never needs them.
    """

    def __init__(self, name: str, tracks: list, rest_local: np.ndarray, root_spaces: list):
        super().__init__(name, tracks, None)
        self.rest_local = rest_local
        self.root_spaces = [(list(roots), sampler) for roots, sampler in root_spaces if roots]
        self.roots = sorted(j for roots, _ in self.root_spaces for j in roots)

    @property
    def rest_trs(self):
        if self._rest_trs is None:
            from ... import transforms

            self._rest_trs = transforms.decompose_trs(self.rest_local)
        return self._rest_trs

    @rest_trs.setter
    def rest_trs(self, value) -> None:
        self._rest_trs = value

    def composed_joints(self) -> list[int]:
        animated = self.joints()
        return animated + sorted(set(self.roots) - set(animated))

    def compose(self, t: np.ndarray, scratch: np.ndarray | None = None) -> np.ndarray:
        # The base class composes the animated joints (roots_to_world stays
        # None, so it moves none of them); the roots are placed here.
        out = super().compose(t, scratch)
        column = {j: c for c, j in enumerate(self.composed_joints())}
        n_animated = len(self.joints())
        for roots, sampler in self.root_spaces:
            to_world = sampler(t)
            for j in roots:
                c = column[j]
                local = out[c] if c < n_animated else self.rest_local[j]
                out[c] = local @ to_world
        return out
