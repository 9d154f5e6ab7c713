"""Embodiment-specific decoders: canonical skeleton states -> native joint targets (paper, Sec. III-E)."""

from .base import Decoder
from .config import DecoderConfig
from .factory import DECODER_KINDS, make_decoder, summarize
from .feedback import next_policy_state
from .pcc_decoder import PCCDecoder
from .placo_decoder import PlacoDecoder
from .result import DecodeResult, DecodeStatus
from .skeleton_interface import InterfaceStep, SkeletonInterface
from .target import DecoderInputError, SkeletonTarget

__all__ = [
    "Decoder", "DecoderConfig", "DECODER_KINDS", "make_decoder", "summarize", "next_policy_state",
    "PCCDecoder", "PlacoDecoder", "DecodeResult", "DecodeStatus", "DecoderInputError", "SkeletonTarget",
    "InterfaceStep", "SkeletonInterface",
]
