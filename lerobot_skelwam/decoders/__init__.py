"""Embodiment-specific decoders: canonical skeleton states -> native joint targets (paper, Sec. III-E)."""

from .base import Decoder
from .config import DecoderConfig
from .pcc_decoder import PCCDecoder
from .placo_decoder import PlacoDecoder
from .result import DecodeResult, DecodeStatus
from .target import DecoderInputError, SkeletonTarget

__all__ = ["Decoder", "DecoderConfig", "PCCDecoder", "PlacoDecoder", "DecodeResult", "DecodeStatus", "DecoderInputError", "SkeletonTarget"]
