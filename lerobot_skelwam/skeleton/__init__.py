"""The canonical skeleton: pure geometry (torch, and NumPy twins for the decoders), no robot and no simulator."""

from .canonical_state import (
    BODY,
    GEOMETRIC_DIM,
    JAW,
    JAW_CLOSED,
    JAW_OPEN,
    ROTATION,
    SKELETON_DEFINITION,
    STATE_DIM,
    TCP_POSITION,
    CanonicalTarget,
    decode_canonical_state,
    encode_canonical_state,
    jaw_state,
)
from .centerline import NUM_CENTERLINE_SAMPLES, ArcLengthPlan, centerline_length
from .normalization import SkeletonNormalizer
from .pcc import pcc_arc_transform
from .rotation import angle_between, matrix_to_rot6d, rot6d_to_matrix, rotate_towards, rotation_angle_between
from .task_frame import TaskFrame

__all__ = [
    "BODY", "GEOMETRIC_DIM", "JAW", "JAW_CLOSED", "JAW_OPEN", "ROTATION", "SKELETON_DEFINITION", "STATE_DIM", "TCP_POSITION",
    "CanonicalTarget", "decode_canonical_state", "encode_canonical_state", "jaw_state",
    "NUM_CENTERLINE_SAMPLES", "ArcLengthPlan", "centerline_length",
    "SkeletonNormalizer", "pcc_arc_transform",
    "angle_between", "matrix_to_rot6d", "rot6d_to_matrix", "rotate_towards", "rotation_angle_between", "TaskFrame",
]
