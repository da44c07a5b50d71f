"""The 15 keypoints of the study, their bones, and the puppet's lengths for a 1.7 m adult.

Keypoints are the first 15 of OpenPose BODY_25 (chapter 3 of seed 000, Fig. 2): 0 nose, 1 neck,
2-4 right shoulder/elbow/wrist, 5-7 left, 8 mid-hip, 9-11 right hip/knee/ankle, 12-14 left.

Lengths (Fig. 3 of the study gives a 1.7 m person's lengths only in a figure) follow the segment
ratios of Drillis & Contini as tabulated by Winter (*Biomechanics and Motor Control of Human
Movement*, Fig. 4.1), as fractions of the height ``H``:

==============================  =========  =============================================
segment                         ratio      note
==============================  =========  =============================================
mid-hip -> neck (trunk)         0.288 H    shoulder height 0.818 H minus hip 0.530 H
shoulder width                  0.259 H    joint to joint
hip width                       0.120 H    hip joint centres (0.191 H is bitrochanteric)
upper arm                       0.186 H
forearm (elbow -> wrist)        0.146 H
thigh (hip -> knee)             0.245 H    0.530 H - 0.285 H
shank (knee -> ankle)           0.246 H    0.285 H - 0.039 H
neck -> nose                    0.080 H up, 0.050 H forward (chosen; not in Winter)
==============================  =========  =============================================

The **model frame** of the rigid body (puppet-II, Fig. 5a) has axes (person's left, down, backward)
with the origin at the mid-hip, so that at zero rotation the puppet stands upright facing the camera
(``-z``); it is right-handed like the camera frame.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

__all__ = [
    "BODY",
    "BONES",
    "JOINT_NAMES",
    "LIMBS",
    "NOSE_OFFSET",
    "Puppet",
    "body_model",
    "bone_lengths",
    "puppet",
]

JOINT_NAMES = (
    "nose",
    "neck",
    "r_shoulder",
    "r_elbow",
    "r_wrist",
    "l_shoulder",
    "l_elbow",
    "l_wrist",
    "mid_hip",
    "r_hip",
    "r_knee",
    "r_ankle",
    "l_hip",
    "l_knee",
    "l_ankle",
)
"""Names of the 15 keypoints, in BODY_25 order (indices 0-14)."""

BODY = (8, 9, 12, 1, 2, 5)
"""Joints of the rigid body of puppet-II: mid-hip, right/left hip, neck, right/left shoulder."""

LIMBS = {"r_arm": (2, 3, 4), "l_arm": (5, 6, 7), "r_leg": (9, 10, 11), "l_leg": (12, 13, 14)}
"""Each limb as (root, middle, end): shoulder-elbow-wrist or hip-knee-ankle."""

BONES = (
    (8, 9),
    (9, 10),
    (10, 11),
    (8, 12),
    (12, 13),
    (13, 14),
    (8, 1),
    (1, 2),
    (2, 3),
    (3, 4),
    (1, 5),
    (5, 6),
    (6, 7),
    (1, 0),
)
"""The 14 (parent, child) bones of the puppet, from the mid-hip outwards (the order of Puppet-I)."""

NOSE_OFFSET = (0.080, 0.050)
"""Neck -> nose as fractions of the height: (up, forward)."""


class Puppet(NamedTuple):
    """Segment lengths in metres (a pytree of scalars).

    Attributes:
        trunk: mid-hip to neck.
        shoulder_width, hip_width: between the left and right joints.
        upper_arm, forearm, thigh, shank: limb segments.
        nose_up, nose_forward: neck to nose, vertical and forward components.
    """

    trunk: float
    shoulder_width: float
    hip_width: float
    upper_arm: float
    forearm: float
    thigh: float
    shank: float
    nose_up: float
    nose_forward: float

    def limb(self, name: str) -> tuple[float, float]:
        """``(l1, l2)``: upper and lower segment lengths of ``"r_arm"``, ``"l_leg"``, ..."""
        return (self.upper_arm, self.forearm) if "arm" in name else (self.thigh, self.shank)


def puppet(height: float = 1.7) -> Puppet:
    """The puppet's lengths for a person of ``height`` metres (ratios in the module docstring).

    Example:
        >>> p = puppet(1.7)
        >>> round(p.thigh, 4), round(p.shoulder_width, 3)
        (0.4165, 0.44)
    """
    if not height > 0:
        raise ValueError(f"height must be positive, got {height}")
    H = float(height)
    return Puppet(
        0.288 * H,
        0.259 * H,
        0.120 * H,
        0.186 * H,
        0.146 * H,
        0.245 * H,
        0.246 * H,
        NOSE_OFFSET[0] * H,
        NOSE_OFFSET[1] * H,
    )


def body_model(p: Puppet, dtype=None) -> jnp.ndarray:
    """The rigid body (Fig. 5a) in the model frame, rows in :data:`BODY` order: ``(6, 3)`` metres.

    Mid-hip at the origin, hips on the lateral axis, neck and shoulders ``trunk`` above (``-y``).
    """
    dtype = dtype or jnp.zeros(0).dtype
    t, s, h = (jnp.asarray(v, dtype) for v in (p.trunk, p.shoulder_width / 2, p.hip_width / 2))
    o = jnp.zeros((), dtype)
    rows = [[o, o, o], [-h, o, o], [h, o, o], [o, -t, o], [-s, -t, o], [s, -t, o]]
    return jnp.stack([jnp.stack(r) for r in rows])


def nose_model(p: Puppet, dtype=None) -> jnp.ndarray:
    """The nose in the model frame ``(3,)``: above and in front (``-z``) of the neck."""
    dtype = dtype or jnp.zeros(0).dtype
    t, up, fwd = (jnp.asarray(v, dtype) for v in (p.trunk, p.nose_up, p.nose_forward))
    return jnp.stack([jnp.zeros((), dtype), -t - up, -fwd])


def bone_lengths(points) -> jnp.ndarray:
    """Lengths of the :data:`BONES` of poses ``(..., 15, 3)``: ``(..., 14)`` metres."""
    points = jnp.asarray(points)
    if points.shape[-2:] != (15, 3):
        raise ValueError(f"points must end in (15, 3), got shape {points.shape}")
    a = np.array([b[0] for b in BONES])
    b = np.array([b[1] for b in BONES])
    return jnp.linalg.norm(points[..., b, :] - points[..., a, :], axis=-1)
