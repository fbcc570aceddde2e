"""Scenes: the triangle mesh with mpcat40 semantics and its ground-truth top-down maps."""

from navkit.scene.mesh import GroundTruthMaps, SceneMesh

__all__ = ["GroundTruthMaps", "SceneMesh"]
