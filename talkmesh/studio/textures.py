"""Procedural textures of the demo face: skin with pores and freckles (so optical flow has detail to hold),
lips, brows, hair, eyes, teeth, tongue and the dark mouth cavity. BGR float32 images in [0, 1]."""
import cv2
import numpy as np

from talkmesh.studio.layout import smoothstep

TEXELS_PER_CM = 40


def value_noise(rng, shape, wavelength_px):
    """Smooth noise with features about ``wavelength_px`` texels wide, zero mean, unit-ish amplitude. (h, w)"""
    coarse = (max(2, int(shape[0] / wavelength_px) + 2), max(2, int(shape[1] / wavelength_px) + 2))
    field = rng.standard_normal(coarse).astype(np.float32)
    return cv2.resize(field, (shape[1], shape[0]), interpolation=cv2.INTER_CUBIC)


def noise_texture(seed, size, octaves=5, decay=0.7, blur_px=1.0, grey_range=(20, 235)):
    """Grey multi-octave noise with detail at every scale, like skin under studio light: (h, w) uint8.

    Parameters
    ----------
    seed : int
    size : (width, height)
    octaves : int
        Scales of 1, 2, 4 ... pixels.
    decay : float
        Amplitude ratio from one octave to the next coarser one.
    blur_px : float
        Gaussian blur (sigma) of the sum.
    grey_range : (int, int)
        Darkest and brightest grey level.
    """
    rng = np.random.default_rng(seed)
    width, height = size
    image = np.zeros((height, width), np.float32)
    for octave in range(octaves):
        cell = 2 ** octave
        noise = rng.normal(size=(height // cell + 2, width // cell + 2)).astype(np.float32)
        image += cv2.resize(noise, (width + 2 * cell, height + 2 * cell), interpolation=cv2.INTER_CUBIC)[
            cell:cell + height, cell:cell + width] * (decay ** octave)
    image = cv2.GaussianBlur(image, (0, 0), blur_px)
    return cv2.normalize(image, None, grey_range[0], grey_range[1], cv2.NORM_MINMAX).astype(np.uint8)


def _bgr(rgb):
    return np.asarray(rgb, dtype=np.float32)[::-1]


def _distance_to_polyline(x, y, polyline):
    best = np.full(x.shape, np.inf)
    for (x0, y0), (x1, y1) in zip(polyline[:-1], polyline[1:]):
        dx, dy = x1 - x0, y1 - y0
        t = np.clip(((x - x0) * dx + (y - y0) * dy) / (dx * dx + dy * dy), 0.0, 1.0)
        best = np.minimum(best, np.hypot(x - x0 - t * dx, y - y0 - t * dy))
    return best


def skin_texture(layout, rng):
    """The face texture over the rest plane: u spans x across the face, v runs from the top of the head down."""
    i = layout.identity
    width_cm, height_cm = 2 * i.face_half_width, 2 * i.face_half_height
    shape = (int(height_cm * TEXELS_PER_CM), int(width_cm * TEXELS_PER_CM))
    v, u = (np.mgrid[0:shape[0], 0:shape[1]] + 0.5) / np.array(shape)[:, None, None]
    x = (u - 0.5) * width_cm
    y = layout.centre_y + i.face_half_height - v * height_cm
    fine = value_noise(rng, shape, 4) * 0.06 + value_noise(rng, shape, 10) * 0.06
    mid = value_noise(rng, shape, 30) * 0.05 + value_noise(rng, shape, 90) * 0.04
    texture = np.ones(shape + (3,), np.float32) * _bgr(i.skin_rgb)
    texture *= (1.0 + fine + mid)[..., None]
    # freckles and pores: sparse small dark spots
    spots = (value_noise(rng, shape, 3) > 2.0).astype(np.float32)
    spots = cv2.GaussianBlur(spots, (0, 0), 1.2)
    texture *= (1.0 - 0.5 * np.clip(spots, 0, 1))[..., None]
    # cheek colour
    blush = sum(np.exp(-((x - s * 4.0) ** 2 + (y - i.mouth_y - 2.2) ** 2) / 3.0) for s in (1, -1))
    texture = texture * (1 - 0.12 * blush[..., None]) + 0.12 * blush[..., None] * _bgr((0.85, 0.45, 0.45))
    # shadowed sockets and lid creases
    for side, (cx, cy) in enumerate(layout.eye_centres):
        texture *= (1.0 - 0.12 * np.exp(-((x - cx) / 1.9) ** 2 - ((y - cy) / 1.0) ** 2))[..., None]
        t = np.clip((x - cx) / i.eye_half_width, -1.2, 1.2)
        crease = layout.lid(side, np.clip(t, -1, 1), True)[..., 1] + 0.42
        texture *= (1.0 - 0.25 * np.exp(-((y - crease) / 0.06) ** 2) * smoothstep(1.25, 0.9, np.abs(t)))[..., None]
        polyline = layout.brow(side, np.linspace(0.0, 1.0, 12))
        distance = _distance_to_polyline(x, y, polyline)
        along = np.clip(np.abs(x - polyline[0, 0]) / np.abs(polyline[-1, 0] - polyline[0, 0]), 0, 1)
        thickness = 0.30 - 0.16 * along
        strands = value_noise(rng, shape, 3) * 0.5 + 0.5
        hair_mask = smoothstep(thickness, thickness * 0.55, distance) * np.clip(0.55 + strands * 0.6, 0, 1)
        texture = texture * (1 - hair_mask[..., None]) + hair_mask[..., None] * _bgr(i.hair_rgb)
    # lips: vermilion with fine vertical creases, darker at the corners
    lip_distance = np.abs(layout.lip_distance(x, y))
    within = smoothstep(i.mouth_half_width + 0.2, i.mouth_half_width + 0.05, np.abs(x))
    lips = smoothstep(1.08, 0.92, lip_distance) * within
    creases = cv2.resize(rng.standard_normal((8, shape[1] // 3)).astype(np.float32), (shape[1], shape[0]),
                         interpolation=cv2.INTER_CUBIC)
    lip_colour = _bgr(i.lip_rgb) * (1.0 + 0.07 * creases + 0.5 * fine)[..., None]
    texture = texture * (1 - lips[..., None]) + lips[..., None] * lip_colour
    corners = sum(np.exp(-((x - s * i.mouth_half_width) ** 2 + (y - layout.slit_y(i.mouth_half_width)) ** 2) / 0.08)
                  for s in (1, -1))
    texture *= (1.0 - 0.35 * corners)[..., None]
    # nostrils
    for s in (1, -1):
        texture *= (1.0 - 0.45 * np.exp(-((x - s * 0.5) / 0.22) ** 2 - ((y - i.nose_tip_y + 0.42) / 0.1) ** 2))[..., None]
    # hair over the top and the sides of the head
    hairline = layout.centre_y + i.face_half_height * 0.6 - 0.9 * (x / i.face_half_width) ** 2
    sides = smoothstep(0.78, 0.9, np.abs(x) / i.face_half_width) * smoothstep(i.eye_y, i.eye_y + 2.5, y)
    hair = np.maximum(smoothstep(hairline - 0.15, hairline + 0.35, y), sides)
    streaks = cv2.resize(rng.standard_normal((shape[0] // 2, 40)).astype(np.float32), (shape[1], shape[0]),
                         interpolation=cv2.INTER_CUBIC)
    hair_colour = _bgr(i.hair_rgb) * (1.0 + 0.25 * streaks + 0.4 * fine)[..., None]
    texture = texture * (1 - hair[..., None]) + hair[..., None] * hair_colour
    return np.clip(texture, 0.0, 1.0).astype(np.float32)


def eye_texture(layout, rng, size=256):
    """Sclera, iris and pupil on the eyeball cap; the pupil sits at uv (0.5, 0.5)."""
    i = layout.identity
    v, u = (np.mgrid[0:size, 0:size] + 0.5) / size
    radius = np.hypot(u - 0.5, v - 0.5)
    angle = np.arctan2(v - 0.5, u - 0.5)
    sine = 1.0 / np.sin(np.radians(105.0))
    iris_radius = 0.5 * (0.6 / layout.eyeball_radius) * sine
    pupil_radius = 0.5 * (0.22 / layout.eyeball_radius) * sine
    sclera = np.ones((size, size, 3), np.float32) * _bgr((0.93, 0.9, 0.88))
    veins = np.clip(value_noise(rng, (size, size), 6) - 1.6, 0, 1)
    sclera = sclera * (1 - 0.4 * veins[..., None]) + 0.4 * veins[..., None] * _bgr((0.8, 0.3, 0.3))
    radial = 0.75 + 0.25 * np.sin(angle * 37.0 + 3.0 * value_noise(rng, (size, size), 20))
    iris = _bgr(i.iris_rgb) * (radial * (0.7 + 0.6 * radius / iris_radius))[..., None]
    texture = np.where((radius < iris_radius)[..., None], iris, sclera)
    limbus = np.exp(-((radius - iris_radius) / 0.01) ** 2)
    texture *= (1 - 0.6 * limbus)[..., None]
    texture = np.where((radius < pupil_radius)[..., None], np.float32(0.03), texture)
    return np.clip(texture, 0, 1).astype(np.float32)


def teeth_texture(rng, size=(64, 256)):
    """Teeth: ivory crowns with dark gaps between them, gums at v near 0."""
    v, u = (np.mgrid[0:size[0], 0:size[1]] + 0.5) / np.array(size)[:, None, None]
    texture = np.ones(size + (3,), np.float32) * _bgr((0.93, 0.9, 0.8))
    texture *= (1 + 0.04 * value_noise(rng, size, 8))[..., None]
    tooth = (u * 11.0) % 1.0
    gaps = np.exp(-(np.minimum(tooth, 1 - tooth) / 0.04) ** 2)
    texture *= (1 - 0.55 * gaps)[..., None]
    gum = smoothstep(0.22, 0.12, v)
    texture = texture * (1 - gum[..., None]) + gum[..., None] * _bgr((0.8, 0.42, 0.45))
    texture *= (0.75 + 0.25 * smoothstep(0.0, 0.25, np.minimum(u, 1 - u)))[..., None]  # darker at the back
    return np.clip(texture, 0, 1).astype(np.float32)


def tongue_texture(rng, size=(64, 128)):
    texture = np.ones(size + (3,), np.float32) * _bgr((0.72, 0.35, 0.38))
    texture *= (1 + 0.1 * value_noise(rng, size, 5))[..., None]
    v = (np.arange(size[0]) + 0.5)[:, None] / size[0]
    texture *= (1 - 0.5 * v)[..., None]
    return np.clip(texture, 0, 1).astype(np.float32)


def cavity_texture(rng, size=(64, 64)):
    v = (np.arange(size[0]) + 0.5)[:, None] / size[0]
    texture = np.ones(size + (3,), np.float32) * _bgr((0.2, 0.06, 0.07))
    texture *= (1 - 0.7 * v)[..., None] * (1 + 0.1 * value_noise(rng, size, 6))[..., None]
    return np.clip(texture, 0, 1).astype(np.float32)


def make_textures(layout, seed):
    """Textures by part, in :data:`talkmesh.studio.rig.PARTS` order."""
    rng = np.random.default_rng([seed, 3])
    teeth = teeth_texture(rng)
    inner_lip = np.ones((4, 4, 3), np.float32) * _bgr(np.array(layout.identity.lip_rgb) * 0.55)
    return [skin_texture(layout, rng), eye_texture(layout, rng), teeth, teeth, tongue_texture(rng),
            cavity_texture(rng), inner_lip]
