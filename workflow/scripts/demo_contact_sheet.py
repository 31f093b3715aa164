"""Snakemake adapter for the demo_contact_sheet rule."""
import cv2
import numpy as np

from talkmesh.io.atomic import atomic_path
from talkmesh.io.video import read_frames
from talkmesh.stages import job
from talkmesh.studio.film import contact_sheet

with job(snakemake.log[0]):
    with np.load(snakemake.input.truth) as truth:
        phones, fps = truth["frame_phone"], float(truth["fps"])
    picks = np.linspace(0, len(phones) - 1, 12).round().astype(int)
    frames = read_frames(snakemake.input.video, indices=picks)
    labels = [f"frame {i}  {i / fps:.1f} s  /{phones[i]}/" for i in picks]
    with atomic_path(snakemake.output[0]) as temporary:
        cv2.imwrite(str(temporary), contact_sheet(frames, labels))
