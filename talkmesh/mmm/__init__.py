"""The Multidimensional Morphable Model of the mouth (Ezzat et al. 2002): the model and its prototypes, warp
kernels and synthesis, analysis of corpus frames, phone labels and trajectories, and new speech pasted onto the
head video."""
