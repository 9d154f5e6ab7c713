"""Pick the decoder that fits an embodiment."""

from __future__ import annotations

from ..embodiments import ContinuumEmbodiment, Embodiment
from .base import Decoder
from .pcc_decoder import PCCDecoder
from .placo_decoder import PlacoDecoder
from .result import DecodeResult, DecodeStatus

DECODER_KINDS = ("full", "eef")


def make_decoder(embodiment: Embodiment, kind: str = "full", **kwargs) -> Decoder:
    """``full``: TCP + centerline posture + continuity; ``eef``: TCP + continuity only (EEF-IK, "w/o D").
    Rigid arms get the Placo decoder, the continuum arm the PCC decoder. ``kwargs`` go to the decoder."""
    if kind not in DECODER_KINDS:
        raise ValueError(f"unknown decoder kind {kind!r}; choose one of {DECODER_KINDS}")
    cls = PCCDecoder if isinstance(embodiment, ContinuumEmbodiment) else PlacoDecoder
    return cls(embodiment, use_body=kind == "full", **kwargs)


def summarize(results: list[DecodeResult]) -> dict:
    """Report of a decoded sequence: reached fraction, which states were not reached, largest joint step."""
    steps = [float((b.x - a.x).abs().max()) for a, b in zip(results, results[1:])]
    return {
        "states": len(results),
        "reached_fraction": sum(r.reached for r in results) / max(len(results), 1),
        "unreachable": [i for i, r in enumerate(results) if r.status is DecodeStatus.UNREACHABLE],
        "clipped": [i for i, r in enumerate(results) if r.status is DecodeStatus.CLIPPED],
        "max_joint_step": max(steps, default=0.0),
        "max_tcp_position_error_reached": max((r.tcp_position_error for r in results if r.reached), default=0.0),
    }
