"""The parametric continuum arm: closed-form PCC kinematics and its exact MuJoCo discretisation.

Coordinates x = [theta_x, theta_y] per section (radians, two-angle form), then the tool roll
(radians). The arm stands on its base along +z: a rigid mount of ``base_length``, the PCC
sections, a roll stage of ``tool_length`` ending at the flange, then the gripper.

MuJoCo has no constant-curvature joint, so each section is split at fixed arc fractions
(``breakpoints``) into sub-arcs. Between nodes the chain rotates about the section's bending
axis by half of each adjacent sub-arc's bend (three hinges x, y, z: an exact Euler
decomposition) and translates along the chord (a slide joint carries the chord's deviation from
the sub-arc length). The nodes therefore lie exactly on the PCC arcs for every bend; the
centerline samples are nodes by construction, so simulation and closed form agree to rounding.
"""

from __future__ import annotations

import functools

from dataclasses import dataclass

import mujoco
import torch

from ..skeleton.centerline import ArcLengthPlan
from ..skeleton.pcc import arc_shape_functions, bend_angle, pcc_arc_transform

BACKBONE_RGBA = (0.9, 0.55, 0.2, 1.0)
_HINGE_AXES = ((1, 0, 0), (0, 1, 0), (0, 0, 1))
_TINY_MASS, _TINY_INERTIA = 1e-3, 1e-7
# The sub-arc capsules overlap their neighbours by construction: they collide with the world
# (contype 1 objects) but not with each other (contype 2 & conaffinity 1 = 0).
_BACKBONE_CONTACT = dict(contype=2, conaffinity=1)


@dataclass(frozen=True)
class ContinuumGeometry:
    """Lengths (metres) of the centerline pieces and where the samples fall on them.

    Pieces, in order: base mount, one arc per section, roll stage, gripper (flange to TCP).
    """

    base_length: float
    section_lengths: tuple[float, ...]
    tool_length: float
    tcp_length: float
    links_per_section: int

    @property
    def num_sections(self) -> int:
        return len(self.section_lengths)

    @property
    def piece_lengths(self) -> list[float]:
        return [self.base_length, *self.section_lengths, self.tool_length, self.tcp_length]

    @property
    def plan(self) -> ArcLengthPlan:
        return ArcLengthPlan.from_piece_lengths(self.piece_lengths)

    def breakpoints(self, section: int) -> tuple[float, ...]:
        """Arc fractions of the nodes of ``section``: uniform links plus the samples on it."""
        plan = self.plan
        fractions = {k / self.links_per_section for k in range(self.links_per_section + 1)}
        fractions |= {f for p, f in zip(plan.piece, plan.fraction) if p == section + 1}
        return tuple(sorted(round(f, 12) for f in fractions))


def _euler_xyz(R: torch.Tensor) -> torch.Tensor:
    """Intrinsic x-y-z angles (a, b, c) with R = Rx(a) Ry(b) Rz(c); (..., 3, 3) -> (..., 3)."""
    a = torch.atan2(-R[..., 1, 2], R[..., 2, 2])
    b = torch.asin(R[..., 0, 2].clamp(-1.0, 1.0))
    c = torch.atan2(-R[..., 0, 1], R[..., 0, 0])
    return torch.stack([a, b, c], dim=-1)


@functools.cache
def _node_fractions(geometry: ContinuumGeometry, section: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Section ``section``'s discretisation: the bend fraction of each node's hinge and the arc
    fraction of each link between nodes (hinges sit at link midpoints, half a link at either end)."""
    bp = geometry.breakpoints(section)
    deltas = [bp[j + 1] - bp[j] for j in range(len(bp) - 1)]
    rot_fracs = [deltas[0] / 2] + [(deltas[j - 1] + deltas[j]) / 2 for j in range(1, len(deltas))] + [deltas[-1] / 2]
    return tuple(rot_fracs), tuple(deltas)


def sim_joint_positions(geometry: ContinuumGeometry, x: torch.Tensor) -> torch.Tensor:
    """PCC coordinates (..., 2 * sections + 1) -> positions of the discretised model's joints,
    in the order ``build_pcc_spec`` creates them: per section, each node's hinge angles (x-y-z) then
    the following link's slide, the last node without one; then the roll."""
    out = []
    for s in range(geometry.num_sections):
        rot_fracs, deltas = (torch.tensor(v, dtype=x.dtype, device=x.device) for v in _node_fractions(geometry, s))
        bend = x[..., 2 * s : 2 * s + 2]
        R, _ = pcc_arc_transform(bend[..., None, :] * rot_fracs[:, None], 0.0)
        hinges = _euler_xyz(R)  # (..., nodes, 3)
        _, g = arc_shape_functions(bend_angle(bend)[..., None] * deltas / 2)
        slides = (geometry.section_lengths[s] * deltas * (g - 1.0))[..., None]  # (..., links, 1)
        links = torch.cat([hinges[..., :-1, :], slides], dim=-1).flatten(-2)
        out += [links, hinges[..., -1, :]]
    out.append(x[..., -1:])
    return torch.cat(out, dim=-1)


def closed_form_kinematics(
    geometry: ContinuumGeometry, x: torch.Tensor
) -> tuple[list[tuple[torch.Tensor, torch.Tensor]], torch.Tensor]:
    """Exact PCC forward kinematics in the base frame.

    Returns the poses (R, p) at the start of every centerline piece and at the TCP (base origin,
    section starts, roll-stage start, flange, TCP) and the six arc-length samples (..., 6, 3).
    All arcs (whole sections and the partial arcs up to samples) go through one batched call.
    """
    S = geometry.num_sections
    plan = geometry.plan
    arc_samples = [(i, piece - 1, frac) for i, (piece, frac) in enumerate(zip(plan.piece, plan.fraction)) if 1 <= piece <= S]
    bends = x[..., : 2 * S].unflatten(-1, (S, 2))
    fracs = torch.tensor([1.0] * S + [f for _, _, f in arc_samples], dtype=x.dtype, device=x.device)
    sections = list(range(S)) + [s for _, s, _ in arc_samples]
    lengths = torch.tensor([geometry.section_lengths[s] for s in sections], dtype=x.dtype, device=x.device) * fracs
    R_arc, p_arc = pcc_arc_transform(bends[..., sections, :] * fracs[:, None], lengths)

    batch = x.shape[:-1]
    R = torch.eye(3, dtype=x.dtype, device=x.device).expand(*batch, 3, 3)
    p = torch.zeros(*batch, 3, dtype=x.dtype, device=x.device)
    frames = [(R, p)]
    p = p + geometry.base_length * R[..., :, 2]
    frames.append((R, p))
    for s in range(S):
        p = p + (R @ p_arc[..., s, :, None])[..., 0]
        R = R @ R_arc[..., s, :, :]
        frames.append((R, p))
    roll = x[..., -1]
    c, s_ = torch.cos(roll), torch.sin(roll)
    zero, one = torch.zeros_like(roll), torch.ones_like(roll)
    Rz = torch.stack([torch.stack([c, -s_, zero], -1), torch.stack([s_, c, zero], -1), torch.stack([zero, zero, one], -1)], -2)
    R = R @ Rz
    p = p + geometry.tool_length * R[..., :, 2]
    frames.append((R, p))
    frames.append((R, p + geometry.tcp_length * R[..., :, 2]))

    points = [None] * len(plan.piece)
    for k, (i, s, _) in enumerate(arc_samples):
        R0, p0 = frames[s + 1]
        points[i] = p0 + (R0 @ p_arc[..., S + k, :, None])[..., 0]
    for i, (piece, frac) in enumerate(zip(plan.piece, plan.fraction)):
        if points[i] is None:  # on a straight piece
            p0, p1 = frames[piece][1], frames[piece + 1][1]
            points[i] = p0 + frac * (p1 - p0)
    return frames, torch.stack(points, dim=-2)


def _moving_body(parent: mujoco.MjsBody, name: str, pos=(0.0, 0.0, 0.0)) -> mujoco.MjsBody:
    body = parent.add_body(name=name, pos=list(pos))
    body.explicitinertial = True
    body.mass = _TINY_MASS
    body.inertia = [_TINY_INERTIA] * 3
    return body


def build_pcc_spec(
    name: str, geometry: ContinuumGeometry, joint_names: tuple[str, ...], position_limits, radius: float
) -> tuple[mujoco.MjSpec, str, dict[int, tuple[str, tuple[float, float, float]]]]:
    """Spec of the discretised arm. Returns (spec, base body name, {sample index: (body, pos in body)})."""
    spec = mujoco.MjSpec()
    spec.modelname = name
    spec.compiler.autolimits = True
    spec.compiler.degree = False
    base = spec.worldbody.add_body(name="pcc_base")
    base.add_geom(
        type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, 0, 0, geometry.base_length], size=[radius * 1.3, 0, 0],
        rgba=[0.3, 0.3, 0.32, 1], **_BACKBONE_CONTACT,
    )
    plan = geometry.plan
    n_arc = geometry.num_sections
    rigid_piece_body = {0: ("pcc_base", geometry.base_length), n_arc + 1: ("roll_stage", geometry.tool_length), n_arc + 2: ("tool", geometry.tcp_length)}
    sample_sites = {
        i: (rigid_piece_body[p][0], (0.0, 0.0, f * rigid_piece_body[p][1]))
        for i, (p, f) in enumerate(zip(plan.piece, plan.fraction))
        if p in rigid_piece_body
    }
    parent = base.add_body(name="s1_start", pos=[0, 0, geometry.base_length])
    for s in range(geometry.num_sections):
        bp = geometry.breakpoints(s)
        on_section = {round(f, 12): i for i, (p, f) in enumerate(zip(plan.piece, plan.fraction)) if p == s + 1}
        # (bend limit of either angle) bounds every Euler angle of a partial rotation
        if 0.0 in on_section:
            sample_sites[on_section[0.0]] = (parent.name, (0.0, 0.0, 0.0))
        bend_lim = max(abs(v) for v in position_limits[2 * s]) + max(abs(v) for v in position_limits[2 * s + 1])
        for j in range(len(bp)):
            for axis_name, axis in zip("xyz", _HINGE_AXES):
                parent = _moving_body(parent, f"s{s + 1}_n{j}_r{axis_name}")
                parent.add_joint(
                    name=f"s{s + 1}_n{j}_r{axis_name}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=list(axis),
                    range=[-bend_lim, bend_lim], limited=mujoco.mjtLimited.mjLIMITED_TRUE, armature=0.01, damping=0.5,
                )
            if j == len(bp) - 1:
                break
            sub_length = geometry.section_lengths[s] * (bp[j + 1] - bp[j])
            parent.add_geom(
                type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, 0, 0, sub_length], size=[radius, 0, 0], rgba=list(BACKBONE_RGBA),
                **_BACKBONE_CONTACT,
            )
            parent = _moving_body(parent, f"s{s + 1}_n{j + 1}", pos=(0, 0, sub_length))
            parent.add_joint(
                name=f"s{s + 1}_n{j + 1}_chord", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1],
                range=[-sub_length, 0.0], limited=mujoco.mjtLimited.mjLIMITED_TRUE, armature=0.01, damping=0.5,
            )
            if round(bp[j + 1], 12) in on_section:
                sample_sites[on_section[round(bp[j + 1], 12)]] = (parent.name, (0.0, 0.0, 0.0))
    roll = _moving_body(parent, "roll_stage")
    roll.add_joint(
        name=joint_names[-1], type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1], range=list(position_limits[-1]),
        limited=mujoco.mjtLimited.mjLIMITED_TRUE, armature=0.01, damping=0.5,
    )
    roll.add_geom(
        type=mujoco.mjtGeom.mjGEOM_CYLINDER, fromto=[0, 0, 0, 0, 0, geometry.tool_length], size=[radius * 1.1, 0, 0],
        rgba=[0.3, 0.3, 0.32, 1], **_BACKBONE_CONTACT,
    )
    roll.add_body(name="tool", pos=[0, 0, geometry.tool_length])
    return spec, "pcc_base", sample_sites
