"""The analytic layout of the demo face: where eyes, brows, nose, lips and jaw sit, and the skin's depth.

All lengths are centimetres in the rig frame: x towards the subject's left (the viewer's right), y up,
z out of the face towards the camera. The seed varies the proportions, so no two seeds share a face.
"""
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Identity:
    """Proportions and colours of one synthetic person."""

    face_half_width: float
    face_half_height: float
    eye_x: float
    eye_y: float
    eye_half_width: float
    eye_upper_height: float
    eye_lower_depth: float
    brow_lift: float
    nose_tip_y: float
    nose_height: float
    mouth_y: float
    mouth_half_width: float
    upper_lip_height: float
    lower_lip_height: float
    chin_y: float
    skin_rgb: tuple
    lip_rgb: tuple
    iris_rgb: tuple
    hair_rgb: tuple

    @classmethod
    def from_seed(cls, seed):
        rng = np.random.default_rng([seed, 1])

        def vary(value, spread):
            return float(value * (1.0 + spread * rng.uniform(-1.0, 1.0)))

        skin_tone = rng.uniform(0.0, 1.0)
        skin = np.array([0.93, 0.76, 0.64]) * (1 - skin_tone) + np.array([0.55, 0.38, 0.28]) * skin_tone
        lip = skin * np.array([0.92, 0.62, 0.62]) + rng.uniform(-0.03, 0.03, 3)
        return cls(
            face_half_width=vary(7.4, 0.06),
            face_half_height=vary(10.4, 0.05),
            eye_x=vary(3.1, 0.06),
            eye_y=vary(2.3, 0.08),
            eye_half_width=vary(1.25, 0.07),
            eye_upper_height=vary(0.52, 0.12),
            eye_lower_depth=vary(0.33, 0.12),
            brow_lift=vary(1.45, 0.1),
            nose_tip_y=vary(-1.3, 0.15),
            nose_height=vary(2.3, 0.1),
            mouth_y=vary(-4.3, 0.06),
            mouth_half_width=vary(2.45, 0.08),
            upper_lip_height=vary(0.78, 0.12),
            lower_lip_height=vary(0.95, 0.12),
            chin_y=vary(-8.6, 0.04),
            skin_rgb=tuple(float(c) for c in np.clip(skin, 0, 1)),
            lip_rgb=tuple(float(c) for c in np.clip(lip, 0, 1)),
            iris_rgb=tuple(float(c) for c in rng.uniform([0.15, 0.12, 0.05], [0.45, 0.45, 0.4])),
            hair_rgb=tuple(float(c) for c in np.array([0.32, 0.22, 0.14]) * rng.uniform(0.25, 1.3)),
        )


def smoothstep(edge0, edge1, x):
    """Hermite step from 0 at edge0 to 1 at edge1, elementwise."""
    t = np.clip((np.asarray(x, dtype=np.float64) - edge0) / (edge1 - edge0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


class Layout:
    """Curves and surfaces of one identity's face, as functions of rest-plane coordinates (x, y)."""

    lip_gap = 0.06  # cm between the inner lip contours at rest: closed lips show a thin dark line
    eyeball_radius = 1.45

    def __init__(self, identity):
        self.identity = identity
        i = identity
        self.centre_y = 0.6
        self.eye_centres = np.array([[i.eye_x, i.eye_y], [-i.eye_x, i.eye_y]])  # left (x > 0), right
        self.eyeball_centres = np.array([[x, y, self.base_depth(x, y) - 0.55 - self.eyeball_radius]
                                         for x, y in self.eye_centres])

    # --- outline and depth -------------------------------------------------------------------
    def inside_outline(self, x, y, margin=0.0):
        i = self.identity
        return ((x / (i.face_half_width - margin)) ** 2 + ((y - self.centre_y) / (i.face_half_height - margin)) ** 2) < 1.0

    def outline(self, angles):
        i = self.identity
        return np.stack([i.face_half_width * np.cos(angles), self.centre_y + i.face_half_height * np.sin(angles)], -1)

    def base_depth(self, x, y):
        """Skin depth z (cm) before eye sockets are wrapped around the eyeballs."""
        i = self.identity
        x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
        u = x / (i.face_half_width * 1.06)
        v = (y - self.centre_y) / (i.face_half_height * 1.12)
        z = 6.2 * np.sqrt(np.clip(1.0 - u * u - v * v, 0.02, None))
        # narrower jaw: the lower face curves back at the sides
        z -= 1.2 * smoothstep(-1.0, -8.0, y) * (x / i.face_half_width) ** 2
        # nose: a ridge from between the eyes to the tip, and the nostril wings
        ridge_top, tip = i.eye_y + 0.3, i.nose_tip_y
        along = np.clip((ridge_top - y) / (ridge_top - tip), 0.0, 1.15)
        ridge_width = 0.45 + 0.55 * along
        z += i.nose_height * along ** 1.5 * np.exp(-(x / ridge_width) ** 2) * smoothstep(tip - 0.9, tip, y)
        z += 0.45 * np.exp(-((np.abs(x) - 1.05) / 0.45) ** 2 - ((y - tip - 0.15) / 0.45) ** 2)
        # eye sockets and brow ridge
        for ex, ey in self.eye_centres:
            z -= 0.75 * np.exp(-((x - ex) / 1.6) ** 2 - ((y - ey) / 1.0) ** 2)
        z += 0.35 * np.exp(-((y - i.eye_y - i.brow_lift) / 0.7) ** 2) * smoothstep(5.0, 3.5, np.abs(x))
        # lips protrude, the philtrum dips, the chin pushes forward, a groove below the lower lip
        slit = self.slit_y(x)
        z += 0.55 * np.exp(-(x / (i.mouth_half_width * 1.15)) ** 4 - ((y - slit) / 1.1) ** 2)
        z += 0.45 * np.exp(-(x / 2.0) ** 2 - ((y - i.chin_y - 1.0) / 1.1) ** 2)
        z -= 0.18 * np.exp(-(x / 1.4) ** 2 - ((y - (slit - i.lower_lip_height - 0.45)) / 0.35) ** 2)
        # the lip edges roll inwards towards the slit, so parted lips show a rounded edge
        inside_mouth = np.abs(x) < i.mouth_half_width
        z -= 0.22 * np.exp(-((y - slit) / 0.18) ** 2) * np.where(inside_mouth, 1.0 - (x / i.mouth_half_width) ** 2, 0.0)
        return z

    def depth(self, x, y):
        """Skin depth z (cm): the base surface, lifted over each eyeball so closed lids cover the eye."""
        x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
        z = self.base_depth(x, y)
        for cx, cy, cz in self.eyeball_centres:
            r2 = self.eyeball_radius ** 2 - (x - cx) ** 2 - (y - cy) ** 2
            lid = np.where(r2 > 0, cz + np.sqrt(np.clip(r2, 0, None)) + 0.12, -np.inf)
            z = np.where(lid > -np.inf, np.logaddexp(12 * z, 12 * np.maximum(lid, -1e3)) / 12, z)
        return z

    # --- mouth ---------------------------------------------------------------------------------
    def slit_y(self, x):
        """Height of the line where the lips meet; the corners turn up a little."""
        i = self.identity
        return i.mouth_y + 0.12 * (np.asarray(x) / i.mouth_half_width) ** 2

    def inner_lip(self, t, upper):
        """Points of the inner lip contour, t in [-1, 1] from the right corner to the left one. (k, 2)"""
        i = self.identity
        x = i.mouth_half_width * t
        half_gap = 0.5 * self.lip_gap * (1.0 - t * t)
        return np.stack([x, self.slit_y(x) + (half_gap if upper else -half_gap)], -1)

    def outer_lip(self, t, upper):
        """Points of the outer lip contour (the vermilion border), t in [-1, 1]. (k, 2)"""
        i = self.identity
        half_width = i.mouth_half_width + 0.14
        x = half_width * t
        if upper:
            bow = 1.0 - 0.22 * np.exp(-(x / 0.3) ** 2) + 0.1 * np.exp(-((np.abs(x) - 0.55) / 0.35) ** 2)
            height = i.upper_lip_height * np.clip(1.0 - t * t, 0, None) ** 0.55 * bow
            return np.stack([x, self.slit_y(x) + height], -1)
        height = i.lower_lip_height * np.clip(1.0 - t * t, 0, None) ** 0.5
        return np.stack([x, self.slit_y(x) - height], -1)

    def lip_distance(self, x, y):
        """Signed vertical position relative to the slit, in units of the local lip height.

        0 on the slit, 1 on the upper vermilion border, -1 on the lower one; meaningful within the mouth width.
        """
        i = self.identity
        t = np.clip(np.asarray(x) / (i.mouth_half_width + 0.14), -0.999, 0.999)
        d = np.asarray(y) - self.slit_y(x)
        upper = np.maximum(self.outer_lip(t, True)[..., 1] - self.slit_y(x), 0.05)
        lower = np.maximum(self.slit_y(x) - self.outer_lip(t, False)[..., 1], 0.05)
        return np.where(d >= 0, d / upper, d / lower)

    # --- eyes and brows -------------------------------------------------------------------------
    def lid(self, side, t, upper):
        """Points of an eyelid edge, side 0 = left eye (x > 0), 1 = right; t in [-1, 1] from the outer corner
        (t = -1 is towards the viewer's left) to the other. (k, 2)"""
        i = self.identity
        cx, cy = self.eye_centres[side]
        x = cx + i.eye_half_width * t
        inner = -np.sign(cx) * t  # +1 at the inner corner (towards the nose)
        if upper:
            y = cy + i.eye_upper_height * (1.0 - t * t) * (1.0 + 0.18 * inner)
        else:
            y = cy - i.eye_lower_depth * (1.0 - t * t) * (1.0 - 0.12 * inner)
        y = y + 0.06 * (-inner)  # outer corners sit a little higher
        return np.stack([x, y], -1)

    def closed_lid_y(self, side, t):
        """Where the lids meet when the eye is closed: a quarter of the way up from the lower lid. (k,)"""
        lower = self.lid(side, t, upper=False)[..., 1]
        upper = self.lid(side, t, upper=True)[..., 1]
        return lower + 0.25 * (upper - lower)

    def brow(self, side, t):
        """Points along a brow, t in [0, 1] from the inner end to the outer end. (k, 2)"""
        i = self.identity
        cx, cy = self.eye_centres[side]
        x = np.sign(cx) * (0.9 + (abs(cx) + i.eye_half_width + 0.5 - 0.9) * t)
        y = cy + i.brow_lift * (0.85 + 0.35 * np.sin(np.pi * np.clip(t * 0.9 + 0.1, 0, 1)) - 0.12 * t)
        return np.stack([x, y], -1)
