"""Filming the performance: frames of the rig under its head motion, a backdrop, and a contact sheet."""
import cv2
import numpy as np

from talkmesh.core import render
from talkmesh.studio.textures import value_noise


def backdrop(size, seed):
    """A soft studio wall with a little texture: (height, width, 3) float32 BGR in [0, 1]."""
    width, height = size
    rng = np.random.default_rng([seed, 7])
    rows = np.linspace(0.0, 1.0, height)[:, None]
    columns = np.linspace(-1.0, 1.0, width)[None, :]
    light = 0.42 - 0.1 * rows - 0.06 * columns ** 2
    grain = 0.02 * value_noise(rng, (height, width), max(width / 40, 2)) + 0.01 * value_noise(rng, (height, width), 3)
    tint = np.array([0.95, 1.0, 1.02], np.float32)
    return np.clip((light + grain)[..., None] * tint, 0, 1).astype(np.float32)


class Filming:
    """Renders frames of one performance of one rig."""

    def __init__(self, rig, performance, camera, seed, supersample=1):
        self.rig = rig
        self.performance = performance
        self.camera = camera
        self.supersample = supersample
        self.background = backdrop(camera.size, seed)
        self.material = rig.face_part.astype(np.int32)

    def frame(self, index):
        """The rendered frame ``index``: (height, width, 3) uint8 BGR."""
        p = self.performance
        vertices = self.rig.pose(p["weights"][index])
        camera_vertices = vertices @ p["R"][index].T + p["T"][index]
        return render.render(self.camera, camera_vertices, self.rig.faces, self.rig.uv, self.material,
                             self.rig.textures, supersample=self.supersample, background=self.background)

    def frames(self, start, stop):
        for index in range(start, stop):
            yield self.frame(index)


def contact_sheet(frames, labels, columns=4, width=320):
    """Tile frames into one picture with a label under each. frames: list of (h, w, 3) uint8 BGR."""
    tiles = []
    for frame, label in zip(frames, labels):
        scale = width / frame.shape[1]
        tile = cv2.resize(frame, (width, int(round(frame.shape[0] * scale))), interpolation=cv2.INTER_AREA)
        strip = np.full((22, width, 3), 24, np.uint8)
        cv2.putText(strip, label, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (235, 235, 235), 1, cv2.LINE_AA)
        tiles.append(np.vstack([tile, strip]))
    while len(tiles) % columns:
        tiles.append(np.zeros_like(tiles[0]))
    rows = [np.hstack(tiles[i:i + columns]) for i in range(0, len(tiles), columns)]
    return np.vstack(rows)
