"""Cassie robot model: constants, MJCF builder, track scene and kinematic helpers."""

from cassie_dash.model.mjcf import ModelConfig, build_xml, load_model

__all__ = ["ModelConfig", "build_xml", "load_model"]
