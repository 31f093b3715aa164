"""Deliverables for animation tools: blendshape fits and glTF, ARKit and Live Link Face curves, the word,
phone and viseme timeline, and Blender scenes."""
