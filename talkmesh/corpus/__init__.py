"""The corpus stages: digitizing the talking-face video, speech synthesis and forced alignment, head-motion
removal (face regions, homographies, stabilization) and dense flow to the reference mouth."""
