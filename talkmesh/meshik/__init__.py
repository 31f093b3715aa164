"""Meshes from points: example meshes, MeshIK (Sumner et al. 2005) in their feature space, the baselines it is
measured against, the mapping of 2D points to handle targets, and a clip's meshes frame by frame.

``MeshIK`` is the solver users import: ``from talkmesh.meshik import MeshIK``.
"""
__all__ = ["MeshIK"]


def __getattr__(name):
    # The solver (numba, scipy.sparse) loads on first use, so the modules that need none of it, such as
    # talkmesh.meshik.speech for `talkmesh animate`, import quickly.
    if name == "MeshIK":
        from talkmesh.meshik.solver import MeshIK

        return MeshIK
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
