"""The work of the rules in ``workflow/rules/demo.smk`` that is more than one library call."""
from talkmesh.studio import demo
from talkmesh.studio.performance import studio_camera
from talkmesh.studio.rig import load_rig


def demo_record(rig_path, size, seed, held_out_count, truth_path, audio_path, transcript_path, seconds=None,
                held_out=None, points_path=None):
    """Rules ``demo_record_corpus`` (``seconds`` of corpus sentences, the first frame's points to
    ``points_path``) and ``demo_record_held_out`` (``held_out``: the held-out sentence's name, ``heldout01``...).

    Returns
    -------
    sentences : list of str
    result : dict
        :func:`talkmesh.studio.demo.record`'s truth arrays.
    """
    rig = load_rig(rig_path)
    camera = studio_camera(*size)
    if held_out is not None:
        number = int(held_out.removeprefix("heldout"))
        sentences = [demo.held_out_sentence(number, held_out_count)]
        seed = demo.held_out_seed(seed, number)
    else:
        sentences = demo.corpus_sentences(seconds, held_out_count)
    return sentences, demo.record(rig, sentences, camera, seed, truth_path, audio_path, transcript_path, points_path)
