"""A synthetic corpus of frame phones and per-frame parameters, for the speech-model tests."""
import numpy as np


def random_phone_labels(spoken, rng, sentences, lengths=(3, 9)):
    """Frame phones of ``sentences`` sentences of 8 random ``spoken`` phones, each lasting ``lengths`` frames (a
    half-open range), with 12 silent frames before, between and after them. list of str"""
    labels = []
    for _ in range(sentences):
        phones = rng.integers(0, len(spoken), 8)
        labels += ["SIL"] * 12 + [spoken[i] for i in phones for _ in range(rng.integers(*lengths))]
    return labels + ["SIL"] * 12


def smoothed_phone_corpus(targets, seed=0, sentences=15, noise=0.01, lead=0):
    """Frame phones and parameters: each phone's target, ``lead`` frames early (anticipation), blended by a
    3-frame moving average (coarticulation), plus noise; sentences of 8 random phones of 3-8 frames, apart by 12
    silent frames.

    Parameters
    ----------
    targets : dict of str to (d,) list
        The parameters of each phone, ``SIL`` included.

    Returns
    -------
    labels : (T,) str
    parameters : (T, d) float64
    """
    rng = np.random.default_rng(seed)
    labels = random_phone_labels([phone for phone in targets if phone != "SIL"], rng, sentences)
    raw = np.array([targets[label] for label in labels], dtype=np.float64)
    ahead = np.concatenate([raw[lead:], np.repeat(raw[-1:], lead, axis=0)])
    kernel = np.ones(3) / 3
    smooth = np.stack([np.convolve(np.pad(ahead[:, k], 1, mode="edge"), kernel, "valid")
                       for k in range(raw.shape[1])], 1)
    return np.array(labels), smooth + rng.normal(scale=noise, size=smooth.shape)
