"""Feature vertices found on a frontal render of the neutral mesh, against the ids a mesh comes with.

:func:`talkmesh.meshik.feature_vertices.find_feature_vertices` (the fallback of ``meshik_prepare`` when no feature
vertex list is given or lies beside the meshes) on:

- the demo rig (``build_rig(0)``), against the rig's own 48 feature vertex ids;
- when the real data is present (TALKMESH_DATA, default ../shared/data), the ICT Face Model's neutral head
  (26,719 vertices, eyeballs, teeth and lashes included), against the ids the studio derives from its iBUG-68
  list (``vertex_indices.json``, ``idx_to_landmark_verts``, by
  :func:`talkmesh.meshik.feature_vertices.features_from_ibug68`, the detector's definition of each point), and
  against the face vertex nearest to each point of the same landmarks weighed here by
  ``talkmesh.tracking.landmarks.IBUG68_TO_POINTS`` (jaw line iBUG 1, 4, 6, 7, 8, 9, 10, 12, 15, eye lids and
  nose tip as means), a check written apart from the library's: the two agree unless two points share a
  nearest vertex.

Per point group (eyes, brows, nose, outer lips, inner lips, jaw and chin) and over all 48: mean and largest
distance from the found vertex to the listed one, in mesh units and in % of the listed outer eye corners'
distance (the eye span), and the time the finder takes (wall, whole call).

Run: python -m benchmarks.feature_vertices  ->  results/benchmarks/feature_vertices.json
"""
import json
import os
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from talkmesh.core.features import EYE_OUTER_CORNERS, FEATURE_NAMES
from talkmesh.meshik.examples import load_mesh
from talkmesh.meshik.feature_vertices import find_feature_vertices

REPOSITORY = Path(__file__).resolve().parents[1]
GROUPS = {"eyes": range(8), "brows": range(8, 14), "nose": range(14, 18), "outer lips": range(18, 30),
          "inner lips": range(30, 38), "jaw and chin": range(38, 48), "all": range(48)}


def compare(vertices, found, listed):
    """Per group: mean and largest distance of found to listed vertices, in mesh units and % of the eye span."""
    distance = np.linalg.norm(vertices[found] - vertices[listed], axis=1)
    eye_span = float(np.linalg.norm(vertices[listed[EYE_OUTER_CORNERS[0]]] - vertices[listed[EYE_OUTER_CORNERS[1]]]))
    groups = {}
    for group, members in GROUPS.items():
        part = distance[list(members)]
        groups[group] = {"mean": float(part.mean()), "max": float(part.max()),
                         "mean_percent": float(100 * part.mean() / eye_span),
                         "max_percent": float(100 * part.max() / eye_span),
                         "worst_point": FEATURE_NAMES[list(members)[int(part.argmax())]]}
    return {"eye_span": eye_span, "groups": groups,
            "per_point_percent": {name: round(float(100 * value / eye_span), 2)
                                  for name, value in zip(FEATURE_NAMES, distance)}}


def timed_find(vertices, faces, where):
    start = time.perf_counter()
    found = find_feature_vertices(vertices, faces, where)
    return found, time.perf_counter() - start


def demo_case():
    from talkmesh.studio.rig import build_rig

    rig = build_rig(0)
    found, seconds = timed_find(rig.neutral, rig.faces, "the demo rig")
    return {"vertices": len(rig.neutral), "seconds": seconds,
            "against_own_ids": compare(rig.neutral, found, np.asarray(rig.feature_vertices))}


def ict_case(folder):
    from talkmesh.studio.real_rig import ICT_FACE_AREA, read_feature_vertices
    from talkmesh.tracking.landmarks import IBUG68_TO_POINTS

    vertices, faces = load_mesh(folder / "generic_neutral_mesh.obj")
    found, seconds = timed_find(vertices, faces, folder)
    face_area = np.arange(*ICT_FACE_AREA)
    listed = read_feature_vertices(folder, vertices, face_area)
    landmarks = np.array(json.loads((folder / "vertex_indices.json").read_text())["idx_to_landmark_verts"])
    _, nearest = cKDTree(vertices[face_area]).query(IBUG68_TO_POINTS @ vertices[landmarks])
    return {"vertices": len(vertices), "seconds": seconds,
            "against_ibug68_ids": compare(vertices, found, listed),
            "against_landmarks_the_detectors_way": compare(vertices, found, face_area[nearest])}


def print_table(name, case):
    print(f"{name}: {case['vertices']} vertices, found in {case['seconds']:.1f} s")
    for against, figures in case.items():
        if not against.startswith("against"):
            continue
        print(f"  {against} (eye span {figures['eye_span']:.2f}): mean / max, units and % of the eye span")
        for group, row in figures["groups"].items():
            print(f"    {group:13s} {row['mean']:6.3f} / {row['max']:6.3f}   {row['mean_percent']:5.1f} % / "
                  f"{row['max_percent']:5.1f} %   worst {row['worst_point']}")


def main():
    from benchmarks.common import write_result

    figures = {"demo_rig": demo_case()}
    data = Path(os.environ.get("TALKMESH_DATA", REPOSITORY.parent / "shared" / "data"))
    if (data / "meshes" / "ict-facekit").is_dir():
        figures["ict_neutral"] = ict_case(data / "meshes" / "ict-facekit")
    for name, case in figures.items():
        print_table(name, case)
    write_result("feature_vertices", figures)


if __name__ == "__main__":
    main()
