"""The face a capture's output describes, in pixels: the rig posed by a batch's channels
and head pose, to lay over the landmarks it was made from (the Rerun recording, the
real-video evaluation)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from mocapnet_total.camera import Camera
from mocapnet_total.face.rig import Rig, load_rig

if TYPE_CHECKING:
    from mocapnet_total.face.capture import FaceBatch

__all__ = ["reproject"]


def reproject(batch: FaceBatch, camera: Camera, rig: Rig | None = None) -> np.ndarray:
    """Pixels (N, 70, 2) of the rig posed by a batch's channels and head pose, with the
    identity each frame was solved with (the person learnt so far; the mean face where
    none): what the output says the face looks like, to lay over the detected
    landmarks."""
    from mocapnet_total.face.identity import identity_basis
    from mocapnet_total.face.sampling import render_faces  # scipy: only when asked for

    rig = rig or load_rig()
    col = {n: i for i, n in enumerate(batch.channel_names)}
    values = batch.values[:, [col[c.name] for c in rig.channels]]
    n = len(batch)
    identity = (batch.identity if batch.identity.shape[:1] == (n,)
                else np.zeros((n, len(identity_basis().names))))
    px, _ = render_faces(rig, values, identity, batch.head_rotation, batch.head_translation,
                         np.broadcast_to(camera.as_array(), (n, 4)))
    return px
