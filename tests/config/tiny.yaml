# The tiny preset for CI and tests: about 10 s of corpus at 320x240, two held-out sentences.
demo:
  seed: 0
  seconds: 10
  width: 320
  height: 240
  held_out: 2
  rig: null
  supersample: 1
  film_chunks: 2

mmm:
  prototypes: 16
  analysis_chunks: 2
  analysis_prior: 1.0

meshik:
  drive:
    constraint_weight: 0.01  # at 320x240 the tracked points are about twice as noisy per face width: soft handles

preview:
  supersample: 1  # the smoke tests check the panels, not their anti-aliasing: a quarter of the mesh render work
