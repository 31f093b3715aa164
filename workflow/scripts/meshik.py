"""Snakemake adapter for the meshik rule."""
import numpy as np

from talkmesh.animate import animate, load_prepared
from talkmesh.constraints import camera_matrix, estimate_field_of_view
from talkmesh.io.records import read_npz, write_npz
from talkmesh.progress import log, to_log

with to_log(snakemake.log[0]):
    params = snakemake.params
    # a drive video's head moves: its pose is removed with the mesh's shape; a synthesized face's head is still
    moving_head = snakemake.wildcards.kind == "drive"
    track = read_npz(snakemake.input.track, "rerun the track rule: snakemake --forcerun track_drive track_speech",
                     keys=("points", "stabilized_points", "image_size"))
    points = track["points"] if moving_head else track["stabilized_points"]
    camera, field_of_view = None, params.field_of_view_deg
    if moving_head and field_of_view == "auto":
        prepared = load_prepared(snakemake.input.examples)
        neutral_handles = prepared["vertices"][int(prepared["reference"])][prepared["handles"]]
        field_of_view = estimate_field_of_view(points, neutral_handles, track["image_size"])
        log.info(f"meshik {snakemake.wildcards.name}: the camera's field of view "
                 + ("cannot be told from the rigid points (the mesh is not this face): an affine camera"
                    if field_of_view is None else f"estimated at {field_of_view:.1f} degrees"))
    if moving_head and field_of_view is not None:
        camera = camera_matrix(field_of_view, track["image_size"])
    settings = params.settings
    weights = animate(load_prepared(snakemake.input.examples), points, snakemake.output.meshes, space=settings["space"],
                      constraint_weight=settings["constraint_weight"], depth=settings["depth"],
                      smoothing=settings["smoothing"], weight_bounds=settings["weight_bounds"], head_pose=moving_head,
                      camera=camera, neutral_frame=None if moving_head else 0, where=snakemake.input.track)
    write_npz(snakemake.output.weights, {"weights": weights})
