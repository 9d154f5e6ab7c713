"""MJCF model of a serial arm from standard Denavit-Hartenberg parameters, with primitive geometry.

Standard DH: T_{i-1,i} = Rz(theta_i + offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i) (metres, radians).
Body ``link_i`` carries hinge ``joint_i`` about its z axis at its origin (DH frame i-1 turned by
the joint); body ``flange`` sits at DH frame n. Each link is drawn as capsules along its d and a
offsets.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

LINK_RGBA = (0.85, 0.85, 0.87, 1.0)


def _quat_rz_rx(theta: float, alpha: float) -> list[float]:
    """Quaternion (w, x, y, z) of Rz(theta) Rx(alpha)."""
    qz = np.array([math.cos(theta / 2), 0, 0, math.sin(theta / 2)])
    qx = np.array([math.cos(alpha / 2), math.sin(alpha / 2), 0, 0])
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, qz, qx)
    return out.tolist()


def build_dh_spec(
    name: str, dh: dict, joint_names: tuple[str, ...], position_limits, link_radius: float
) -> tuple[mujoco.MjSpec, str]:
    """Spec of the arm on a fixed base body; returns (spec, base body name)."""
    d, a, alpha, offset = (list(map(float, dh[k])) for k in ("d", "a", "alpha", "theta_offset"))
    n = len(joint_names)
    if not all(len(v) == n for v in (d, a, alpha, offset)):
        raise ValueError(f"{name}: DH tables must all have {n} entries")
    spec = mujoco.MjSpec()
    spec.modelname = name
    spec.compiler.autolimits = True
    spec.compiler.degree = False
    base = spec.worldbody.add_body(name="link_0")
    base.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[link_radius * 1.4, 0.02, 0], pos=[0, 0, 0.02], rgba=list(LINK_RGBA))
    parent, pos, quat = base, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]
    for i in range(n):
        body = parent.add_body(name=f"link_{i + 1}", pos=pos, quat=quat)
        body.add_joint(
            name=joint_names[i], type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1], range=list(position_limits[i]),
            limited=mujoco.mjtLimited.mjLIMITED_TRUE, damping=2.0, armature=0.05,
        )
        # Geometry in the joint frame (before the offset rotation): along z by d, then along x' by a.
        c, s = math.cos(offset[i]), math.sin(offset[i])
        elbow = [0.0, 0.0, d[i]]
        tip = [a[i] * c, a[i] * s, d[i]]
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[link_radius, 0, 0], rgba=list(LINK_RGBA))
        for p0, p1 in (([0.0, 0.0, 0.0], elbow), (elbow, tip)):
            if np.linalg.norm(np.subtract(p1, p0)) > 1e-6:
                body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=p0 + p1, size=[link_radius * 0.9, 0, 0], rgba=list(LINK_RGBA))
        parent, pos, quat = body, tip, _quat_rz_rx(offset[i], alpha[i])
    parent.add_body(name="flange", pos=pos, quat=quat)
    return spec, "link_0"
