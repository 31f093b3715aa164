"""Meshes from points: example meshes, MeshIK (Sumner et al. 2005) in their feature space, the baselines it is
measured against, the mapping of 2D points to handle targets, and a clip's meshes frame by frame.

``MeshIK`` is the solver users import: ``from talkmesh.meshik import MeshIK``.
"""
from talkmesh.meshik.solver import MeshIK

__all__ = ["MeshIK"]
