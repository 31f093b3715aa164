"""The work of the rules in ``workflow/rules/animate.smk`` that is more than one library call."""
from talkmesh.io.records import read_npz, write_npz
from talkmesh.meshik.animate import animate, load_prepared


def meshik(examples_path, track_path, meshes_folder, weights_path, settings, field_of_view_deg, moving_head):
    """Rules ``meshik`` and ``meshik_corpus``: MeshIK on every frame of a track.

    A filmed head moves (``moving_head``: a drive video, the corpus): its pose is solved and removed with the
    mesh's shape, from the tracked points; a synthesized face's head is still, so its stabilized points are
    solved with the first frame as the neutral one. ``settings`` are the meshik section's for this kind
    (:func:`talkmesh.core.settings.meshik_settings`); ``meshes_folder`` may be None (weights only).

    Returns
    -------
    (T, k) float64
        The example weights of each frame, also written to ``weights_path``.
    """
    track = read_npz(track_path, "track the video again", keys=("points", "stabilized_points", "image_size"))
    points = track["points"] if moving_head else track["stabilized_points"]
    weights = animate(load_prepared(examples_path), points, meshes_folder, **settings, head_pose=moving_head,
                      field_of_view_deg=field_of_view_deg, image_size=track["image_size"],
                      neutral_frame=None if moving_head else 0, where=track_path)
    write_npz(weights_path, {"weights": weights})
    return weights
