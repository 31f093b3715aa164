"""Snakemake adapter for the align_utterance rule (the corpus's is align_corpus)."""
from talkmesh.corpus.align import align
from talkmesh.corpus.speaker_align import realign_recording
from talkmesh.corpus.takes import transcript_arguments
from talkmesh.io.textgrid import label_frames, utterance_frame_count
from talkmesh.stages import job

with job(snakemake.log[0]):
    files = snakemake.input.transcript if "transcript" in snakemake.input.keys() else []
    files = [files] if isinstance(files, str) else list(files)
    text = snakemake.params.get("text")
    arguments = transcript_arguments(files[0]) if files else {"transcript": text} if text else {}
    alignment = align(snakemake.input.audio, **arguments)
    speaker = list(snakemake.input.speaker)  # the corpus speaker's phone models, when the utterance is his
    if speaker and "textgrid" not in arguments:
        alignment = realign_recording(speaker[0], snakemake.input.audio, alignment)
    fps = snakemake.params.fps  # one label per frame of the meshes to come, the first at time 0
    label_frames(alignment, fps, utterance_frame_count(alignment.duration_s, fps), snakemake.output.textgrid,
                 snakemake.output.labels)
