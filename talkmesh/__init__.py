"""talkmesh: speech-driven 3D facial animation.

Modules, in data-flow order (a module imports only from those before it):

- ``talkmesh.errors``, ``talkmesh.progress``: the one user-error type and the progress logger.
- ``talkmesh.io``: one module per file format (ply, obj, exr, textgrid, video, audio).
- ``talkmesh.studio``: the embedded demo studio (rig, speech, articulation, renderer, ground truth).
- ``talkmesh.align``, ``talkmesh.stabilize``, ``talkmesh.flow``: corpus stages.
- ``talkmesh.meshik``: mesh-based inverse kinematics over example meshes.
"""
from talkmesh.errors import InputError

__all__ = ["InputError"]
__version__ = "0.1.0"
