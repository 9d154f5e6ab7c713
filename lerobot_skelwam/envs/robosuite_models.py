"""robosuite 1.4 models of the registry's embodiments, the robots of LIBERO-Cross10 scenes.

Both models are cut from ``Embodiment.mjcf_spec()``, so simulation, FK and IK share one kinematic
source:

- the robot: the embodiment's MJCF under one root body ``skelwam_base`` placed at the MJCF world origin
  (so the root body frame is the embodiment's base frame), every bodies below the flange removed,
  one torque ``motor`` per simulated arm joint, and a ``right_hand`` body at the flange frame
  holding the ``eye_in_hand`` camera at the canonical wrist camera's pose relative to the TCP;
- the gripper: the bodies below the flange (the shared parallel jaw or the native gripper) with
  their tendons, equalities and actuators, re-expressed in the ``right_hand`` frame, plus
  robosuite's ``eef`` body whose ``grip_site`` is the registry TCP.

robosuite keeps only worldbody/asset/actuator/sensor/tendon/equality/contact of a model file, so
both are flattened: no default classes, geom group 0 = collision, 1 = visual, absolute asset paths.
"""

from __future__ import annotations

from xml.etree import ElementTree
from dataclasses import dataclass

import mujoco
import numpy as np

from ..embodiments import Embodiment
from ..embodiments.config import EmbodimentConfig
from ..embodiments.model import SITE_FLANGE, SITE_TCP, subtree_bodies
from ..vision.camera import R_MUJOCO_OPENCV, T_TCP_WRIST_CAMERA, WRIST_FOVY_DEG

ROOT_BODY = "skelwam_base"
HAND_BODY = "right_hand"
EEF_BODY = "eef"
WRIST_CAMERA = "eye_in_hand"
DEFAULT_TORQUE_LIMIT = 100.0  # N m, arm joints of models that declare no actuators (DH and PCC models)
SHARED_JAW_FORCE = 40.0  # N, position actuator of the shared parallel jaw
SHARED_JAW_KP = 400.0  # N/m
MIN_ARMATURE = 0.02  # kg m^2, so robosuite does not put its own (up to 5.0) on joints that have none
MIN_DAMPING = 0.5  # N m s/rad


@dataclass(frozen=True)
class Pose:
    """A rigid transform: position (metres) and quaternion (w, x, y, z)."""

    pos: np.ndarray
    quat: np.ndarray

    @staticmethod
    def of(xpos, xmat) -> Pose:
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, np.asarray(xmat, dtype=np.float64).reshape(9))
        return Pose(np.asarray(xpos, dtype=np.float64).copy(), quat)

    def inverse(self) -> Pose:
        pos, quat = np.zeros(3), np.zeros(4)
        mujoco.mju_negPose(pos, quat, self.pos, self.quat)
        return Pose(pos, quat)

    def __mul__(self, other: Pose) -> Pose:
        pos, quat = np.zeros(3), np.zeros(4)
        mujoco.mju_mulPose(pos, quat, self.pos, self.quat, other.pos, other.quat)
        return Pose(pos, quat)

    def matrix(self) -> np.ndarray:
        T = np.eye(4)
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, self.quat)
        T[:3, :3], T[:3, 3] = R.reshape(3, 3), self.pos
        return T


@dataclass(frozen=True)
class RobosuiteParts:
    """Flattened MJCF texts of one embodiment's robosuite robot and gripper."""

    robot_xml: str
    gripper_xml: str
    sim_joints: tuple[str, ...]  # arm joints of the robot model, in motor order
    gripper_init_qpos: np.ndarray  # open jaw
    open_ctrl: str  # "upper" or "lower": the end of the gripper actuators' range that opens the jaw


def _site_pose(data: mujoco.MjData, name: str) -> Pose:
    return Pose.of(data.site(name).xpos, data.site(name).xmat)


def _body_pose(data: mujoco.MjData, name: str) -> Pose:
    return Pose.of(data.body(name).xpos, data.body(name).xmat)


def _flatten(spec: mujoco.MjSpec, meshdir: str, texturedir: str) -> None:
    """No default classes; group 0 collision, 1 visual (a colliding geom that was visible gets a
    visual twin); absolute asset paths; explicit armature and damping."""
    main = spec.default
    for collection in (spec.geoms, spec.joints, spec.sites, spec.meshes, spec.materials, spec.actuators, spec.equalities, spec.cameras):
        for element in collection:
            element.classname = main
    for body in spec.bodies:
        body.childclass = ""
    for mesh in spec.meshes:
        if mesh.file and not mesh.file.startswith("/"):
            mesh.file = f"{meshdir.rstrip('/')}/{mesh.file}"
    for texture in spec.textures:
        if texture.file and not texture.file.startswith("/"):
            texture.file = f"{texturedir.rstrip('/')}/{texture.file}"
    spec.meshdir = spec.texturedir = ""
    for geom in list(spec.geoms):
        collides = geom.contype != 0 or geom.conaffinity != 0
        visible = geom.group <= 2 and geom.rgba[3] > 0
        if not collides:
            geom.group = 1
            continue
        if visible:
            twin = geom.parent.add_geom()
            for attr in ("type", "size", "pos", "quat", "rgba", "meshname", "material", "fromto"):
                setattr(twin, attr, getattr(geom, attr))
            twin.contype = twin.conaffinity = 0
            twin.group, twin.mass, twin.density = 1, 0.0, 0.0
            twin.name = f"{geom.name}_visual" if geom.name else ""
        geom.group = 0
    for joint in spec.joints:
        joint.armature = max(joint.armature, MIN_ARMATURE)
        joint.damping = max(joint.damping, MIN_DAMPING)
    _drop_unused_assets(spec)


def _drop_unused_assets(spec: mujoco.MjSpec) -> None:
    """Delete the meshes no geom uses, the materials nothing uses and the textures no kept material
    uses. ``attach_body`` copies every asset of the source model, so without this the gripper model
    carried all of the arm's meshes (0.36M vertices of the UR5e's), compiled into every scene unused."""
    meshes = {geom.meshname for geom in spec.geoms}
    materials = {element.material for collection in (spec.geoms, spec.sites, spec.tendons) for element in collection}
    for mesh in [m for m in spec.meshes if m.name not in meshes]:
        spec.delete(mesh)
    for material in [m for m in spec.materials if m.name not in materials]:
        spec.delete(material)
    textures = {name for material in spec.materials for name in material.textures if name}
    for texture in [t for t in spec.textures if t.name not in textures and t.type != mujoco.mjtTexture.mjTEXTURE_SKYBOX]:
        spec.delete(texture)


def _graft(source: mujoco.MjSpec, body: str, root_name: str, pose: Pose) -> mujoco.MjSpec:
    """A new spec whose one root body ``root_name`` holds a copy of ``body``'s subtree (with the
    tendons, equalities, actuators and assets it uses) at ``pose`` relative to the root."""
    spec = mujoco.MjSpec()
    spec.compiler.degree = False
    spec.compiler.boundmass, spec.compiler.boundinertia = 1e-4, 1e-8
    holder = spec.worldbody.add_body(name=root_name).add_frame()
    copy = holder.attach_body(source.copy().body(body), "", "")
    copy.pos, copy.quat = pose.pos.tolist(), pose.quat.tolist()
    return spec


def _open_jaw(gripper: mujoco.MjSpec, open_ctrl: str) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The gripper model and its state after 1 s with the actuators held at their opening end, from
    the model's reference configuration brought within the joint limits (the ViperX's fingers cross
    at 0, which thickened pads could not pass)."""
    model = gripper.copy().compile()
    model.opt.gravity[:] = 0
    data = mujoco.MjData(model)
    for j in np.flatnonzero(model.jnt_limited):
        data.qpos[model.jnt_qposadr[j]] = np.clip(data.qpos[model.jnt_qposadr[j]], *model.jnt_range[j])
    end = 1 if open_ctrl == "upper" else 0
    data.ctrl[:] = model.actuator_ctrlrange[:, end]
    for _ in range(int(1.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    return model, data


def _settle_open_jaw(gripper: mujoco.MjSpec, open_ctrl: str) -> np.ndarray:
    """Gripper joint positions with the jaw open (``_open_jaw``)."""
    model, data = _open_jaw(gripper, open_ctrl)
    return np.array([data.qpos[model.jnt_qposadr[j]] for j in range(model.njnt)])


def _thicken_finger_pads(gripper: mujoco.MjSpec, cfg: EmbodimentConfig) -> None:
    """Grow the gripper's finger pads by ``gripper.pad_thickness`` metres on their face towards the
    jaw's centre plane (TCP y = 0, the jaw open). A pad is a collision box whose thinnest axis lies
    along the fingers' travel (TCP y), off the centre plane; other geoms are left alone."""
    model, data = _open_jaw(gripper, cfg.gripper.open_ctrl)
    tcp = model.body(EEF_BODY).id
    y_tcp, p_tcp = data.xmat[tcp].reshape(3, 3)[:, 1], data.xpos[tcp]
    grown = 0
    for body in gripper.bodies[1:]:
        b = model.body(body.name).id
        R_body, p_body = data.xmat[b].reshape(3, 3), data.xpos[b]
        y_body = R_body.T @ y_tcp  # the fingers' travel in this body's frame
        for geom in body.geoms:
            if geom.type != mujoco.mjtGeom.mjGEOM_BOX or not (geom.contype or geom.conaffinity):
                continue
            R_geom = np.zeros(9)
            mujoco.mju_quat2Mat(R_geom, np.asarray(geom.quat, dtype=float))
            along = R_geom.reshape(3, 3).T @ y_body
            size = np.asarray(geom.size, dtype=float).copy()
            k = int(np.argmin(size))
            side = float((p_body + R_body @ np.asarray(geom.pos) - p_tcp) @ y_tcp)
            if abs(along[k]) < 0.9 or abs(side) < 1e-3:
                continue
            size[k] += cfg.gripper.pad_thickness / 2
            geom.size = size.tolist()
            geom.pos = (np.asarray(geom.pos) - np.sign(side) * cfg.gripper.pad_thickness / 2 * y_body).tolist()
            grown += 1
    if not grown:
        raise ValueError(f"{cfg.name}: gripper.pad_thickness is set, but the gripper has no collision box facing the jaw")


def _wrist_camera_in_tcp() -> Pose:
    """The canonical wrist camera's pose in the TCP frame, MuJoCo camera axes."""
    T = T_TCP_WRIST_CAMERA.copy()
    T[:3, :3] = T[:3, :3] @ R_MUJOCO_OPENCV
    return Pose.of(T[:3, 3], T[:3, :3])


def _jaw_actuator(spec: mujoco.MjSpec, joint: str, ctrlrange) -> None:
    act = spec.add_actuator(name="skelwam_jaw", target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    act.set_to_position(kp=SHARED_JAW_KP)
    act.ctrlrange = list(ctrlrange)
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.forcerange = [-SHARED_JAW_FORCE, SHARED_JAW_FORCE]
    act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE


def _gripper_spec(embodiment: Embodiment, full: mujoco.MjSpec, T_fbody_hand: Pose, T_hand_tcp: Pose) -> mujoco.MjSpec:
    """The bodies below the flange, expressed in the right_hand frame, with robosuite's eef sites at the TCP."""
    cfg = embodiment.config
    # the flange body comes along as a fixed, massless carrier of the gripper bodies
    gripper = _graft(full, cfg.flange.body, "skelwam_gripper_base", T_fbody_hand.inverse())
    carrier = gripper.body(cfg.flange.body)
    arm_joints = {j.name for j in carrier.joints}
    for element in [*carrier.joints, *carrier.geoms, *carrier.sites, *carrier.cameras]:
        gripper.delete(element)
    for element in [*gripper.actuators, *gripper.equalities]:
        if {getattr(element, "target", None), getattr(element, "name1", None), getattr(element, "name2", None)} & arm_joints:
            gripper.delete(element)
    carrier.explicitinertial, carrier.mass, carrier.inertia = True, 1e-4, [1e-8, 1e-8, 1e-8]
    for site in list(gripper.sites):  # registry marker sites stay with the embodiment model
        if site.name in (SITE_TCP, SITE_FLANGE) or site.name.startswith("skelwam_sample_"):
            gripper.delete(site)
    eef = gripper.worldbody.first_body().add_body(name=EEF_BODY, pos=T_hand_tcp.pos.tolist(), quat=T_hand_tcp.quat.tolist())
    eef.add_site(name="grip_site", size=[0.005, 0, 0], rgba=[1, 0, 0, 0.5], group=1)
    eef.add_site(name="grip_site_cylinder", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.002, 10, 0], rgba=[0, 1, 0, 0], group=1)
    for axis, quat in (("x", [0.7071068, 0, 0.7071068, 0]), ("y", [0.7071068, 0.7071068, 0, 0]), ("z", [1, 0, 0, 0])):
        pos = [0.1 * (axis == "x"), 0.1 * (axis == "y"), 0.1 * (axis == "z")]
        eef.add_site(name=f"ee_{axis}", type=mujoco.mjtGeom.mjGEOM_CYLINDER, pos=pos, quat=quat, size=[0.005, 0.1, 0], rgba=[0, 0, 0, 0], group=1)
    eef.add_site(name="ee", size=[0.005, 0, 0], rgba=[0, 0, 1, 0], group=1)
    gripper.worldbody.first_body().add_site(name="ft_frame", size=[0.01, 0, 0], rgba=[1, 0, 0, 0], group=1)
    gripper.add_sensor(name="force_ee", type=mujoco.mjtSensor.mjSENS_FORCE, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="ft_frame")
    gripper.add_sensor(name="torque_ee", type=mujoco.mjtSensor.mjSENS_TORQUE, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="ft_frame")
    if cfg.gripper.type == "shared":
        left = embodiment.gripper_joint_names[0]
        _jaw_actuator(gripper, left, gripper.joint(left).range)
    if not gripper.actuators:
        raise ValueError(f"{cfg.name}: the gripper has no actuator to drive the jaw")
    if cfg.gripper.close_overshoot:  # robosuite maps the closing action to this end of the range
        closing = 0 if cfg.gripper.open_ctrl == "upper" else 1
        for act in gripper.actuators:
            ctrlrange = list(act.ctrlrange)
            if act.inheritrange:  # the joint's range about its centre, as the compiler would set it
                lo, hi = gripper.joint(act.target).range
                ctrlrange = [(lo + hi) / 2 + act.inheritrange * (v - (lo + hi) / 2) for v in (lo, hi)]
            ctrlrange[closing] += cfg.gripper.close_overshoot * (-1.0 if closing == 0 else 1.0)
            act.ctrlrange, act.inheritrange = ctrlrange, 0.0
    _flatten(gripper, full.meshdir, full.texturedir)
    return gripper



def _robot_spec(embodiment: Embodiment, full: mujoco.MjSpec, model: mujoco.MjModel, data: mujoco.MjData, gripper_roots: list[int],
                gripper_bodies: set[int], sim_joints: tuple[str, ...], T_hand_tcp: Pose) -> mujoco.MjSpec:
    """Everything but the gripper under one root body at the MJCF world origin, torque motors, right_hand and camera."""
    cfg = embodiment.config
    tops = [model.body(b).name for b in range(1, model.nbody) if model.body_parentid[b] == 0]
    if len(tops) != 1:
        raise ValueError(f"{cfg.name}: robosuite needs one top-level body, the model has {tops}")
    T_world_top = _body_pose(data, tops[0])
    robot = _graft(full, tops[0], ROOT_BODY, T_world_top)
    for name in [model.body(b).name for b in gripper_roots]:
        robot.delete(robot.body(name))
    for collection in (robot.actuators, robot.tendons, robot.equalities, robot.sensors, robot.keys):
        for element in list(collection):
            robot.delete(element)
    for site in list(robot.sites):
        if site.name == SITE_TCP:
            robot.delete(site)
    torque_limit = float(cfg.simulation.get("torque_limit", DEFAULT_TORQUE_LIMIT))
    limits = {model.actuator(a).name: model.actuator_forcerange[a] for a in range(model.nu) if model.actuator_forcelimited[a]}
    by_joint = {model.joint(model.actuator_trnid[a, 0]).name: model.actuator(a).name for a in range(model.nu)
                if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT}
    for joint in sim_joints:
        force = limits.get(by_joint.get(joint), (-torque_limit, torque_limit))
        motor = robot.add_actuator(name=f"torq_{joint}", target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        motor.ctrlrange = [float(force[0]), float(force[1])]
        motor.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    # the base and the first link sit on the mount: they do not collide (a UR5e drifted 22 mm otherwise)
    first_link = model.jnt_bodyid[model.joint(sim_joints[0]).id]
    quiet = {model.body(b).name for b in range(1, model.nbody) if b <= first_link and b not in gripper_bodies}
    for geom in robot.geoms:
        if geom.parent.name in quiet | {ROOT_BODY}:
            geom.contype = geom.conaffinity = 0
    hand = robot.body(cfg.flange.body).add_body(name=HAND_BODY, pos=list(cfg.flange.pos), quat=list(cfg.flange.quat))
    T_hand_cam = T_hand_tcp * _wrist_camera_in_tcp()
    hand.add_camera(name=WRIST_CAMERA, pos=T_hand_cam.pos.tolist(), quat=T_hand_cam.quat.tolist(), fovy=WRIST_FOVY_DEG)
    _flatten(robot, full.meshdir, full.texturedir)
    return robot


def _frames_model(spec: mujoco.MjSpec) -> mujoco.MjModel:
    """``spec`` compiled without geoms, meshes, materials and textures (nor the contact pairs and sensors
    that may name a geom): its bodies, joints, sites and actuators, with their ids and frames, without
    decoding a mesh. The parts' meshes are decoded once, for their inertias (``_flat_xml``); the full
    model compiled here as well held them all beside that compile (34 MB of the UR5e's peak)."""
    spec = spec.copy()
    for collection in (spec.pairs, spec.sensors, spec.geoms, spec.meshes, spec.materials, spec.textures):
        for element in list(collection):
            spec.delete(element)
    spec.compiler.boundmass, spec.compiler.boundinertia = 1e-4, 1e-8  # bodies whose mass came from their geoms
    return spec.compile()


def robosuite_parts(embodiment: Embodiment) -> RobosuiteParts:
    """Cut the embodiment's model into robosuite's robot and gripper models (see the module docstring)."""
    cfg = embodiment.config
    full = embodiment.mjcf_spec()
    model = _frames_model(full)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    flange_body = model.body(cfg.flange.body).id
    T_world_fbody = Pose.of(data.xpos[flange_body], data.xmat[flange_body])
    T_fbody_hand = Pose(np.array(cfg.flange.pos, dtype=float), np.array(cfg.flange.quat, dtype=float))
    T_hand_tcp = (T_world_fbody * T_fbody_hand).inverse() * _site_pose(data, SITE_TCP)

    gripper_roots = [b for b in range(model.nbody) if model.body_parentid[b] == flange_body and b != flange_body]
    gripper_bodies = set().union(*(subtree_bodies(model, b) for b in gripper_roots)) if gripper_roots else set()
    sim_joints = tuple(model.joint(j).name for j in range(model.njnt) if model.jnt_bodyid[j] not in gripper_bodies)
    if set(sim_joints) != set(embodiment.kinematic_joint_names):
        raise ValueError(f"{cfg.name}: joints outside the gripper {sim_joints} differ from the arm's {embodiment.kinematic_joint_names}")

    gripper = _gripper_spec(embodiment, full, T_fbody_hand, T_hand_tcp)
    robot = _robot_spec(embodiment, full, model, data, gripper_roots, gripper_bodies, sim_joints, T_hand_tcp)
    if cfg.gripper.pad_thickness:
        _thicken_finger_pads(gripper, cfg)
    gripper_init = _settle_open_jaw(gripper, cfg.gripper.open_ctrl)
    return RobosuiteParts(_flat_xml(robot), _flat_xml(gripper), sim_joints, gripper_init, cfg.gripper.open_ctrl)


def _flat_xml(spec: mujoco.MjSpec) -> str:
    """MJCF text without the (now unused) default classes, every body's inertia explicit (as
    compiled here: robosuite's merged scene does not repeat this spec's mass bounds)."""
    model = spec.compile()
    for body in spec.bodies[1:]:
        b = model.body(body.name)
        body.explicitinertial = True
        body.mass, body.ipos, body.iquat = float(b.mass[0]), b.ipos.tolist(), b.iquat.tolist()
        body.inertia = b.inertia.tolist()
    spec.compile()
    root = ElementTree.fromstring(spec.to_xml())
    for default in root.findall("default"):
        root.remove(default)
    for joint in root.find("worldbody").iter("joint"):  # robosuite adds frictionloss 0.1 where it is missing
        if joint.get("frictionloss") is None:
            joint.set("frictionloss", repr(float(model.joint(joint.get("name")).frictionloss[0])))
    return ElementTree.tostring(root, encoding="unicode")


def base_pose_in_world(data: mujoco.MjData, root_body: str = f"robot0_{ROOT_BODY}") -> np.ndarray:
    """(4, 4) pose of the embodiment's base frame (the robot model's root body) in the world."""
    return _body_pose(data, root_body).matrix()


def mount_transform(embodiment: Embodiment) -> Pose:
    """Pose of the embodiment's base relative to where LIBERO mounts the Panda's base
    (``simulation.mount`` in the robot description: ``pos`` metres, ``rpy`` radians; default identity)."""
    mount = embodiment.config.simulation.get("mount", {})
    quat = np.zeros(4)
    rpy = [float(v) for v in mount.get("rpy", (0.0, 0.0, 0.0))]
    mujoco.mju_euler2Quat(quat, np.array(rpy), "xyz")
    return Pose(np.array(mount.get("pos", (0.0, 0.0, 0.0)), dtype=float), quat)
