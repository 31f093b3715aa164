"""talkmesh: speech-driven 3D facial animation.

Packages, lowest first; a module imports only from its own package and those above it in this list (nearer the
data), never from one below (nearer the workflow). ``tests/test_layout.py`` checks it.

- ``talkmesh.core``: the one user-error type, progress logging, the workflow settings, the 48 feature points,
  shared geometry, the renderer (the studio films with it; automatic feature vertices render meshes with it).
- ``talkmesh.io``: one module per file format (ply, obj, exr, textgrid, video, audio, usd, gltf, records), and the
  streamed frame and flow sources the stages read.
- ``talkmesh.corpus``: the corpus stages: digitize, speech synthesis (espeak) and forced alignment, head motion
  (face regions, homographies, stabilization), dense flow.
- ``talkmesh.mmm``: Ezzat's Multidimensional Morphable Model (morphable model, warp kernels, analysis), phone
  labels and trajectories, synthesis of new speech and pasting onto the head video.
- ``talkmesh.tracking``: the 48 points as data and their checks, landmark detection, template windows, the
  tracker, and whole clips.
- ``talkmesh.meshik``: example meshes, MeshIK (deformation gradients, the solver, its baselines), the 2D-to-mesh
  constraints, and a clip's meshes frame by frame. ``talkmesh.meshik.MeshIK`` is the public solver.
- ``talkmesh.export``: blendshape fits and glTF, ARKit and Live Link curves, the timeline, Blender.
- ``talkmesh.studio``: the embedded demo studio (rig, speech, articulation, film, truth).
- ``talkmesh.report``: measures against the demo truth and of a real speaker against his own video, figures and
  the preview video.
- ``talkmesh.stages``: one module per workflow rules file, the rules' work, the rule to rerun for a stale file and
  each rule's library-code digest; the only package that names a rule.
- ``talkmesh.cli``: the ``talkmesh`` command (``talkmesh animate``: one more line of speech from a finished run's model).
"""
from talkmesh.core.errors import InputError

__all__ = ["InputError"]
__version__ = "0.1.0"
