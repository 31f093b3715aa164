"""Snakemake adapter for the meshik and meshik_corpus rules."""
from talkmesh.core.progress import to_log
from talkmesh.io.records import read_npz, write_npz
from talkmesh.meshik.animate import animate, load_prepared

with to_log(snakemake.log[0]):
    params = snakemake.params
    # a filmed head moves: its pose is removed with the mesh's shape; a synthesized face's head is still
    moving_head = params.moving_head
    track = read_npz(snakemake.input.track, "rerun the track rule: snakemake --forcerun track_drive track_speech",
                     keys=("points", "stabilized_points", "image_size"))
    points = track["points"] if moving_head else track["stabilized_points"]
    # the meshik section's settings for this kind (talkmesh.core.settings.meshik_settings)
    weights = animate(load_prepared(snakemake.input.examples), points, snakemake.output.get("meshes"),
                      **params.settings, head_pose=moving_head, field_of_view_deg=params.field_of_view_deg,
                      image_size=track["image_size"], neutral_frame=None if moving_head else 0,
                      where=snakemake.input.track)
    write_npz(snakemake.output.weights, {"weights": weights})
