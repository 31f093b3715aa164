# The tiny preset for CI and tests: about 10 s of corpus at 320x240, one held-out sentence.
demo:
  seed: 0
  seconds: 10
  width: 320
  height: 240
  held_out: 3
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
