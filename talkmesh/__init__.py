"""talkmesh: speech-driven 3D facial animation.

Modules, in data-flow order (a module imports only from those before it):

- ``talkmesh.errors``, ``talkmesh.progress``, ``talkmesh.config``, ``talkmesh.features``: the one user-error
  type, the progress logger, configuration checking, the 48 feature points.
- ``talkmesh.io``: one module per file format (ply, obj, exr, textgrid, video, audio, usd, gltf, records).
- ``talkmesh.render``, ``talkmesh.studio``: the embedded demo studio (rig, speech, articulation, film, truth).
- ``talkmesh.espeak``, ``talkmesh.align``, ``talkmesh.stabilize``, ``talkmesh.flow``, ``talkmesh.corpus``:
  speech synthesis and alignment, head-motion removal, dense flow, and the corpus stages built on them.
- ``talkmesh.mmm``, ``talkmesh.trajectory``, ``talkmesh.speech``: the Multidimensional Morphable Model, phoneme
  trajectories, and the speech path from an utterance to its synthesized face video.
- ``talkmesh.track``, ``talkmesh.constraints``, ``talkmesh.meshes``, ``talkmesh.meshik``, ``talkmesh.animate``:
  48-point tracking, the 2D-to-mesh mapping, example meshes, MeshIK, and a clip's meshes frame by frame.
- ``talkmesh.export``, ``talkmesh.metrics``: exports for animation tools, and measures against the demo truth.
"""
from talkmesh.errors import InputError

__all__ = ["InputError"]
__version__ = "0.1.0"
