"""The workflow's stages: what each rule of ``workflow/rules/*.smk`` runs, and the only part of talkmesh that
names a rule.

The top layer: it may import every other package, and none imports it. The library below raises what went
wrong and which file (an `InputError` marks a damaged or out-of-date file the workflow made as ``stale``);
:func:`job` wraps a rule's work and adds the rule that makes that file, as a ``snakemake --forcerun`` command.
One module per rules file (``stages.corpus`` for ``corpus.smk``, ``stages.metrics`` for ``metrics.smk``, ...)
holds the rules' work that is more than one library call, taking the rule's inputs, outputs and params as
plain values; ``stages.code`` gives each rule the digest of the library code it runs.
"""
import re
from contextlib import contextmanager

from talkmesh.core.errors import InputError
from talkmesh.core.progress import to_log

# Which rule writes each file of results/ (workflow/rules/*.smk; tests/test_stages.py checks the rule names):
# a pattern of the path relative to the working folder, and the rule.
_NAME = r"[^/]+"
PRODUCERS = [
    (r"results/demo/rig(/.*|\.npz)", "demo_rig"),
    (r"results/demo/(truth/corpus\.npz|corpus\.wav|corpus\.txt|points\.json)", "demo_record_corpus"),
    (rf"results/demo/(truth/heldout/{_NAME}\.npz|heldout/{_NAME}/(audio\.wav|transcript\.txt))",
     "demo_record_held_out"),
    (r"results/demo/corpus\.mp4", "demo_corpus_video"),
    (rf"results/demo/heldout/{_NAME}/video\.mp4", "demo_held_out_video"),
    (r"results/corpus/(frames\.mkv|info\.json|audio\.wav)", "digitize"),
    (r"results/corpus/points\.json", "corpus_points"),
    (r"results/corpus/(alignment\.TextGrid|frame_phones\.tsv)", "align_corpus"),
    (rf"results/speech/{_NAME}/(alignment\.TextGrid|frame_phones\.tsv)", "align_utterance"),
    (r"results/corpus/(head_motion\.npz|stabilized\.mkv|mouth\.mkv)", "stabilize"),
    (r"results/corpus/flow/[0-9]+\.exr", "flow"),
    (r"results/mmm/morphable\.npz", "mmm_build"),
    (r"results/mmm/analysis/[0-9]+\.npz", "mmm_analyze"),
    (r"results/mmm/model\.npz", "mmm_train"),
    (rf"results/speech/{_NAME}/(mouth\.mkv|mmm_parameters\.npz)", "synthesize_mouth"),
    (rf"results/speech/{_NAME}/(mouth_viseme_lookup\.mkv|mmm_parameters_viseme_lookup\.npz)",
     "synthesize_mouth_viseme_lookup"),
    (rf"results/speech/{_NAME}/face\.mp4", "paste_face"),
    (rf"results/speech/{_NAME}/track\.npz", "track_speech"),
    (rf"results/drive/{_NAME}/track\.npz", "track_drive"),
    (r"results/corpus/track\.npz", "track_corpus"),
    (r"results/meshik/examples\.npz", "meshik_prepare"),
    (r"results/corpus/weights\.npz", "meshik_corpus"),
    (r"results/meshik/speech_model\.npz", "speech_train"),
    (rf"results/drive/{_NAME}/(meshes(/.*)?|weights\.npz)", "meshik"),
    (rf"results/(speech|drive)/{_NAME}/(blendshape_weights\.npz|blendshape_fit\.json|animation\.glb)", "export_glb"),
]


def producer_rule(path):
    """The rule that writes ``path`` (a file of results/, given relative or absolute), or None.

    >>> producer_rule("results/corpus/flow/003.exr"), producer_rule("/data/corpus.mp4")
    ('flow', None)
    """
    path = str(path).replace("\\", "/")
    for pattern, rule in PRODUCERS:
        if re.search(rf"(^|/){pattern}$", path):
            return rule
    return None


@contextmanager
def rerun_hint():
    """Re-raise a stale-file `InputError` (``error.stale`` set) with the rule to rerun added to its fix.

    An error about a file no rule writes (the user's own inputs), or not marked stale, passes unchanged.
    """
    try:
        yield
    except InputError as error:
        rule = producer_rule(error.stale) if error.stale else None
        if rule is None:
            raise
        fix = f"{error.fix}: " if error.fix else ""
        raise InputError(error.where, error.problem, f"{fix}snakemake --forcerun {rule}",
                         stale=error.stale).with_traceback(error.__traceback__) from None


@contextmanager
def job(log_path):
    """A rule's work: logged to ``log_path`` (:func:`talkmesh.core.progress.to_log`, whose logger it yields), a
    stale input named with the rule to rerun (:func:`rerun_hint`)."""
    with to_log(log_path) as log, rerun_hint():
        yield log
