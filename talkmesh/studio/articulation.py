"""The studio's articulation model: timed phones to blendshape weights, plus blinks and brow motion.

Coarticulation follows Cohen and Massaro's dominance functions: each phone pulls the face towards its
viseme target with a dominance that peaks at the phone's centre and decays exponentially away from it;
the weights at a moment are the dominance-weighted mean of the targets. Bilabials (p b m) then seal the
lips, whatever their neighbours do with the jaw. This model is the studio's own: nothing downstream reads it.
"""
import numpy as np

_SPREAD = {"mouthSmile_L": 1, "mouthSmile_R": 1}
_STRETCH = {"mouthStretch_L": 1, "mouthStretch_R": 1}
_PRESS = {"mouthPress_L": 1, "mouthPress_R": 1}
_UPPER_UP = {"mouthUpperUp_L": 1, "mouthUpperUp_R": 1}
_LOWER_DOWN = {"mouthLowerDown_L": 1, "mouthLowerDown_R": 1}


def _mix(*parts):
    weights = {}
    for amount, shapes in parts:
        for name, share in (shapes.items() if isinstance(shapes, dict) else [(shapes, 1)]):
            weights[name] = weights.get(name, 0.0) + amount * share
    return weights


# viseme target and dominance (strength) per ARPAbet phone
VISEMES = {
    "AA": (_mix((0.55, "jawOpen"), (0.2, _LOWER_DOWN)), 1.0),
    "AE": (_mix((0.45, "jawOpen"), (0.2, _STRETCH), (0.1, _SPREAD)), 1.0),
    "AH": (_mix((0.4, "jawOpen")), 1.0),
    "AO": (_mix((0.45, "jawOpen"), (0.35, "mouthFunnel")), 1.0),
    "AW": (_mix((0.45, "jawOpen"), (0.3, "mouthFunnel"), (0.15, "mouthPucker")), 1.0),
    "AY": (_mix((0.45, "jawOpen"), (0.15, _SPREAD)), 1.0),
    "EH": (_mix((0.35, "jawOpen"), (0.2, _STRETCH)), 1.0),
    "ER": (_mix((0.2, "jawOpen"), (0.4, "mouthFunnel"), (0.2, "mouthPucker")), 1.0),
    "EY": (_mix((0.3, "jawOpen"), (0.25, _SPREAD), (0.15, _STRETCH)), 1.0),
    "IH": (_mix((0.25, "jawOpen"), (0.25, _SPREAD)), 1.0),
    "IY": (_mix((0.15, "jawOpen"), (0.45, _SPREAD), (0.25, _STRETCH)), 1.2),
    "OW": (_mix((0.35, "jawOpen"), (0.5, "mouthFunnel"), (0.3, "mouthPucker")), 1.2),
    "OY": (_mix((0.35, "jawOpen"), (0.4, "mouthFunnel"), (0.2, "mouthPucker")), 1.0),
    "UH": (_mix((0.25, "jawOpen"), (0.4, "mouthFunnel"), (0.3, "mouthPucker")), 1.0),
    "UW": (_mix((0.15, "jawOpen"), (0.8, "mouthPucker"), (0.3, "mouthFunnel")), 2.0),
    "W": (_mix((0.1, "jawOpen"), (0.9, "mouthPucker")), 2.5),
    "R": (_mix((0.15, "jawOpen"), (0.35, "mouthFunnel"), (0.3, "mouthPucker")), 1.2),
    "Y": (_mix((0.15, "jawOpen"), (0.35, _SPREAD)), 0.8),
    "L": (_mix((0.3, "jawOpen")), 0.5),
    "B": (_mix((0.04, "jawOpen"), (0.5, _PRESS)), 4.0),
    "P": (_mix((0.04, "jawOpen"), (0.6, _PRESS)), 4.0),
    "M": (_mix((0.04, "jawOpen"), (0.4, _PRESS)), 4.0),
    "F": (_mix((0.1, "jawOpen"), (0.7, "mouthRollLower"), (0.25, _UPPER_UP)), 3.0),
    "V": (_mix((0.1, "jawOpen"), (0.7, "mouthRollLower"), (0.25, _UPPER_UP)), 3.0),
    "TH": (_mix((0.2, "jawOpen"), (0.1, _UPPER_UP)), 1.2),
    "DH": (_mix((0.2, "jawOpen"), (0.1, _UPPER_UP)), 1.0),
    "S": (_mix((0.1, "jawOpen"), (0.25, _STRETCH), (0.15, _SPREAD)), 1.5),
    "Z": (_mix((0.1, "jawOpen"), (0.25, _STRETCH), (0.15, _SPREAD)), 1.5),
    "SH": (_mix((0.15, "jawOpen"), (0.5, "mouthFunnel"), (0.2, "mouthShrugUpper")), 1.8),
    "ZH": (_mix((0.15, "jawOpen"), (0.5, "mouthFunnel"), (0.2, "mouthShrugUpper")), 1.8),
    "CH": (_mix((0.15, "jawOpen"), (0.5, "mouthFunnel"), (0.2, "mouthShrugUpper")), 1.8),
    "JH": (_mix((0.15, "jawOpen"), (0.5, "mouthFunnel"), (0.2, "mouthShrugUpper")), 1.8),
    "T": (_mix((0.2, "jawOpen")), 0.4),
    "D": (_mix((0.2, "jawOpen")), 0.4),
    "N": (_mix((0.2, "jawOpen")), 0.4),
    "K": (_mix((0.25, "jawOpen")), 0.4),
    "G": (_mix((0.25, "jawOpen")), 0.4),
    "NG": (_mix((0.25, "jawOpen")), 0.4),
    "HH": (_mix((0.3, "jawOpen")), 0.3),
    "SIL": ({}, 0.8),
}
BILABIALS = ("P", "B", "M")
_DECAY_PER_S = 22.0  # dominance falls by e every 45 ms away from the phone's edges


def speech_weights(phones, times, shape_names):
    """Blendshape weights of speech, by Cohen-Massaro coarticulation.

    Parameters
    ----------
    phones : list of (start_s, end_s, phone)
        ARPAbet phones (SIL for silence) tiling the utterance.
    times : (T,) float64
        Times to evaluate, seconds.
    shape_names : list of str
        The rig's shapes; viseme shapes the rig lacks are left out.

    Returns
    -------
    (T, k) float64
        Weights in ``shape_names`` order.
    """
    index = {name: column for column, name in enumerate(shape_names)}
    targets = np.zeros((len(phones), len(shape_names)))
    strengths = np.empty(len(phones))
    for row, (_, _, phone) in enumerate(phones):
        target, strengths[row] = VISEMES[phone]
        for name, value in target.items():
            if name in index:
                targets[row, index[name]] = value
    starts = np.array([p[0] for p in phones])
    ends = np.array([p[1] for p in phones])
    # distance from each phone's core (its middle 60 percent), so long phones hold their shape
    centre, half = 0.5 * (starts + ends), 0.3 * (ends - starts)
    distance = np.maximum(np.abs(times[:, None] - centre[None, :]) - half[None, :], 0.0)
    dominance = strengths[None, :] * np.exp(-_DECAY_PER_S * distance)
    weights = dominance @ targets / dominance.sum(axis=1, keepdims=True)
    return _seal_bilabials(weights, phones, times, index)


def _seal_bilabials(weights, phones, times, index):
    """During p, b and m the lips close whatever the jaw does: mouthClose cancels jawOpen at the lips."""
    if "jawOpen" not in index or "mouthClose" not in index:
        return weights
    seal = np.zeros(len(times))
    for start, end, phone in phones:
        if phone in BILABIALS:
            middle, half = 0.5 * (start + end), 0.5 * (end - start)
            seal = np.maximum(seal, np.clip(1.5 - 1.5 * np.abs(times - middle) / max(half, 1e-3), 0, 1))
    jaw, close = index["jawOpen"], index["mouthClose"]
    weights[:, close] = np.maximum(weights[:, close], seal * weights[:, jaw])
    for name in ("mouthPress_L", "mouthPress_R"):  # pressing closes the last millimetre between the lips
        if name in index:
            weights[:, index[name]] = np.maximum(weights[:, index[name]], seal)
    return weights


def blink_weights(times, rng, mean_interval_s=3.5):
    """Blinks at random times: lids close in 80 ms and open in 170 ms. (T,) in [0, 1]."""
    duration = times[-1] + 1.0 if len(times) else 0.0
    onsets, moment = [], rng.uniform(0.5, mean_interval_s)
    while moment < duration:
        onsets.append(moment)
        moment += 0.6 + rng.exponential(mean_interval_s - 0.6)
    weight = np.zeros(len(times))
    for onset in onsets:
        closing = np.clip((times - onset) / 0.08, 0, 1)
        opening = np.clip(1 - (times - onset - 0.1) / 0.17, 0, 1)
        weight = np.maximum(weight, np.where(times < onset + 0.1, closing, opening) * (times >= onset))
    return weight


def smooth_noise(times, rng, frequencies_hz=(0.15, 0.4, 0.9)):
    """A smooth random signal in about [-1, 1]: a sum of sinusoids with random phases. (T,)"""
    signal = np.zeros(len(times))
    for frequency in frequencies_hz:
        jittered = frequency * rng.uniform(0.7, 1.3)
        signal += np.sin(2 * np.pi * jittered * times + rng.uniform(0, 2 * np.pi)) / len(frequencies_hz)
    return signal


def performance_weights(phones, times, shape_names, rng):
    """All weights of a performance: speech, blinks on both eyes together, and brow motion with the voice.

    Returns
    -------
    (T, k) float64
    """
    weights = speech_weights(phones, times, shape_names)
    index = {name: column for column, name in enumerate(shape_names)}
    blink = blink_weights(times, rng)
    for name in ("eyeBlink_L", "eyeBlink_R"):
        if name in index:
            weights[:, index[name]] = np.maximum(weights[:, index[name]], blink)
    speaking = np.zeros(len(times))
    for start, end, phone in phones:
        if phone != "SIL":
            speaking[(times >= start) & (times < end)] = 1.0
    kernel = np.exp(-0.5 * (np.arange(-15, 16) / 6.0) ** 2)
    speaking = np.convolve(speaking, kernel / kernel.sum(), mode="same")
    brows = {"browInnerUp": 0.25 * speaking * (0.6 + 0.4 * smooth_noise(times, rng)),
             "browOuterUp_L": 0.12 * np.clip(smooth_noise(times, rng), 0, 1),
             "browOuterUp_R": 0.12 * np.clip(smooth_noise(times, rng), 0, 1),
             "browDown_L": 0.1 * np.clip(smooth_noise(times, rng), 0, 1),
             "browDown_R": 0.1 * np.clip(smooth_noise(times, rng), 0, 1)}
    for name, value in brows.items():
        if name in index:
            weights[:, index[name]] += np.clip(value, 0, None)
    return np.clip(weights, 0.0, 1.0)
