"""A real ARKit-named blendshape set as the studio's rig, such as the ICT Face Model (``demo.rig: <folder>``).

The folder holds a neutral mesh (``neutral*`` or ``generic_neutral_mesh*``) and one mesh per expression named as
an ARKit blendshape (``jawOpen.obj``, ``eyeBlink_L.obj`` or ``eyeBlinkLeft.ply``), beside it or in an
``expressions/`` subfolder, all of one connectivity. The 48 feature vertices come from ``vertex_indices.json``
(ICT's 68 iBUG landmarks, ``idx_to_landmark_verts``) or from ``feature_vertices.json`` (48 ids in
:data:`talkmesh.core.features.FEATURE_NAMES` order, as the studio writes them).

Frame and units
    The rig frame of the procedural rig: centimetres, x to the subject's left, y up, z out of the face. A rig
    must come with y up and z forward (ICT, ARKit and glTF do); this is checked on the feature vertices and
    refused otherwise. Lengths are scaled only when the eye corners are clearly not centimetres apart (mm or
    m). The face is then moved (never rotated) so it sits where the procedural face does for the camera at
    :data:`talkmesh.studio.performance.DISTANCE_CM`: mid-way between the eyes and the mouth at
    ``y = FACE_MIDDLE_Y_CM``, the nose tip at ``z = NOSE_TIP_Z_CM``, centred in x.
Parts and materials
    An ICT head (26,719 vertices) keeps all its 17 parts; each gets a material by its vertex range (see
    ``ICT_PARTS``): skin for face and head; an eye texture projected along each eyeball's cornea for the
    eyeballs and for the lacrimal, blend and occlusion layers over them (made for a transparent shader; drawn
    opaque here, so they show the eye behind them); teeth; dark cavity for the mouth and eye sockets; tongue
    colour for gums and tongue. The eyelash strips (also made for alpha) get the skin's projection, so they
    show the lid behind them and the skin texture's lash line. Any other rig is all skin.
Texture
    Skin ``uv`` is a planar frontal projection (u from x, v from y, v = 0 at the top) over the skin's bounding
    box, into a procedural skin with pores and freckles, darker brows and lip colour placed from the feature
    vertices. The seed chooses colours and texture noise only; the geometry is the rig's own.

Why one module: loading, orienting, scaling, texturing and the part materials all key on the rig's vertex ranges
(``ICT_PARTS``) and feature vertices; apart, those ranges would be passed between modules for no reader's gain.
"""
import logging
from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np
from scipy.interpolate import splev, splprep
from scipy.spatial import cKDTree

from talkmesh.core.errors import InputError
from talkmesh.core.features import FEATURE_NAMES
from talkmesh.core.geometry import vertex_normals
from talkmesh.meshik.examples import load_examples
from talkmesh.meshik.feature_vertices import feature_vertices_beside
from talkmesh.studio.layout import Identity, smoothstep
from talkmesh.studio.rig import Rig, build_rig, fit_plane
from talkmesh.studio.textures import TEXELS_PER_CM, cavity_texture, eye_texture, tongue_texture, value_noise

log = logging.getLogger("talkmesh")

# Where the procedural rig puts its face (build_rig: eyes at y ~ 2.1, mouth ~ -4.3, nose tip at z ~ 8.5).
FACE_MIDDLE_Y_CM = -1.0
NOSE_TIP_Z_CM = 8.5
# Outer eye corners of adults are 8-10 cm apart; a rig whose corners are 10x or 0.01x that is in mm or m.
_EYE_SPAN_CM = (4.0, 20.0)
_UNIT_SCALES = {"millimetres": 0.1, "metres": 100.0}

ARKIT_NAMES = (
    "browDown_L", "browDown_R", "browInnerUp", "browOuterUp_L", "browOuterUp_R", "cheekPuff", "cheekSquint_L",
    "cheekSquint_R", "eyeBlink_L", "eyeBlink_R", "eyeLookDown_L", "eyeLookDown_R", "eyeLookIn_L", "eyeLookIn_R",
    "eyeLookOut_L", "eyeLookOut_R", "eyeLookUp_L", "eyeLookUp_R", "eyeSquint_L", "eyeSquint_R", "eyeWide_L",
    "eyeWide_R", "jawForward", "jawLeft", "jawOpen", "jawRight", "mouthClose", "mouthDimple_L", "mouthDimple_R",
    "mouthFrown_L", "mouthFrown_R", "mouthFunnel", "mouthLeft", "mouthLowerDown_L", "mouthLowerDown_R",
    "mouthPress_L", "mouthPress_R", "mouthPucker", "mouthRight", "mouthRollLower", "mouthRollUpper",
    "mouthShrugLower", "mouthShrugUpper", "mouthSmile_L", "mouthSmile_R", "mouthStretch_L", "mouthStretch_R",
    "mouthUpperUp_L", "mouthUpperUp_R", "noseSneer_L", "noseSneer_R", "tongueOut",
)
"""The 52 ARKit blendshapes, spelt as the studio does (``_L``/``_R`` for ARKit's ``Left``/``Right``)."""

# ARKit shapes that some sets (ICT) split into halves; the halves are summed into the ARKit shape.
_SPLIT_SHAPES = ("browInnerUp", "cheekPuff")

MATERIALS = ("skin", "eye", "teeth", "cavity", "tongue")
SKIN, EYE, TEETH, CAVITY, TONGUE = range(len(MATERIALS))

ICT_VERTEX_COUNT = 26719
ICT_FACE_AREA = (0, 9409)  # vertex ids [start, stop) of the face area
# ICT-FaceKit README, "Face Model Topology": part name, first vertex, one past the last, material.
ICT_PARTS = (
    ("face", 0, 9409, SKIN), ("head_and_neck", 9409, 11248, SKIN), ("mouth_socket", 11248, 13294, CAVITY),
    ("eye_socket_left", 13294, 13678, CAVITY), ("eye_socket_right", 13678, 14062, CAVITY),
    ("gums_and_tongue", 14062, 17039, TONGUE), ("teeth", 17039, 21451, TEETH),
    ("eyeball_left", 21451, 23021, EYE), ("eyeball_right", 23021, 24591, EYE),
    ("lacrimal_fluid_left", 24591, 24795, EYE), ("lacrimal_fluid_right", 24795, 24999, EYE),
    ("eye_blend_left", 24999, 25023, EYE), ("eye_blend_right", 25023, 25047, EYE),
    ("eye_occlusion_left", 25047, 25199, EYE), ("eye_occlusion_right", 25199, 25351, EYE),
    ("eyelashes_left", 25351, 26035, SKIN), ("eyelashes_right", 26035, 26719, SKIN),
)
# The outer (sclera and cornea) shell of each ICT eyeball; the iris shell sits inside it.
_ICT_SCLERA = {"left": (21451, 22221), "right": (23021, 23791)}

# --- the files ---------------------------------------------------------------------------------------------

def arkit_name(stem):
    """The studio's spelling of the ARKit blendshape a file stem names, or None.

    Accepts ``eyeBlink_L``, ``eyeBlinkLeft`` and any letter case; the halves of shapes ARKit keeps whole
    (``browInnerUp_L``, ``cheekPuff_R``) are returned as they are.
    """
    return _NAME_LOOKUP.get(stem.lower())


def _name_lookup():
    lookup = {}
    for name in ARKIT_NAMES + tuple(f"{base}_{side}" for base in _SPLIT_SHAPES for side in "LR"):
        lookup[name.lower()] = name
        if name.endswith(("_L", "_R")):
            lookup[(name[:-2] + ("Left" if name.endswith("_L") else "Right")).lower()] = name
    return lookup


_NAME_LOOKUP = _name_lookup()
_MESH_SUFFIXES = (".obj", ".ply")


def find_blendshape_files(folder, neutral=None):
    """The neutral mesh and the ARKit-named expression meshes of a blendshape folder.

    Parameters
    ----------
    folder : str or Path
        Searched with its ``expressions/`` subfolder.
    neutral : str or Path, optional
        The neutral mesh; by default the one file named ``neutral*`` or ``generic_neutral_mesh*``.

    Returns
    -------
    neutral : Path
    expressions : dict of str to Path
        ARKit name (or split half, see :func:`arkit_name`) to file, sorted by name.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(folder, "is not a folder", "set demo.rig to a folder of ARKit-named blendshape meshes")
    meshes = [path for place in (folder, folder / "expressions") if place.is_dir()
              for path in sorted(place.iterdir()) if path.suffix.lower() in _MESH_SUFFIXES]
    if neutral is None:
        candidates = [path for path in meshes if path.stem.lower().startswith(("neutral", "generic_neutral_mesh"))]
        if len(candidates) != 1:
            found = ": " + ", ".join(path.name for path in candidates) if candidates else ""
            raise InputError(folder, f"has {len(candidates)} neutral meshes (files named neutral* or "
                                     f"generic_neutral_mesh*){found}",
                             "keep exactly one neutral mesh in the folder, or pass neutral=")
        neutral = candidates[0]
    neutral = Path(neutral)
    if not neutral.is_absolute() and not neutral.exists():
        neutral = folder / neutral
    expressions, skipped = {}, []
    for path in meshes:
        if path.resolve() == neutral.resolve():
            continue
        name = arkit_name(path.stem)
        if name is None:
            skipped.append(path.stem)
        elif name in expressions:
            raise InputError(path, f"names the shape {name} that {expressions[name].name} already gives",
                             "keep one mesh per blendshape")
        else:
            expressions[name] = path
    if not expressions:
        raise InputError(folder, "has no mesh named as an ARKit blendshape (jawOpen, eyeBlink_L, ...)",
                         "name each expression mesh after its ARKit blendshape")
    if skipped:
        log.info(f"{folder}: not ARKit blendshapes, left out: {', '.join(sorted(skipped))}")
    return neutral, dict(sorted(expressions.items()))


# --- the rig -----------------------------------------------------------------------------------------------

def make_rig(seed=0, rig_folder=None):
    """The studio's rig: the procedural one for ``seed``, or the blendshape set in ``rig_folder``.

    Parameters
    ----------
    seed : int
    rig_folder : str, Path or None
        The ``demo.rig`` setting.

    Returns
    -------
    Rig
    """
    if rig_folder is None:
        return build_rig(seed)
    return load_blendshape_rig(rig_folder, seed=seed)


def load_blendshape_rig(folder, seed=0, neutral=None):
    """Make a studio rig from a folder of ARKit-named blendshape meshes (see the module docstring).

    Parameters
    ----------
    folder : str or Path
    seed : int
        Chooses skin, lip, iris and hair colours and the texture's noise.
    neutral : str or Path, optional
        The neutral mesh, when it is not named ``neutral*`` or ``generic_neutral_mesh*``.

    Returns
    -------
    Rig
        ``part`` and ``face_part`` index :data:`MATERIALS`; ``identity`` is None (the proportions are the
        rig's own).

    Raises
    ------
    InputError
        When the folder has no neutral or no ARKit-named mesh, the meshes differ in connectivity, the feature
        vertices cannot be found, or the face is not in a y-up, z-forward frame.
    """
    folder = Path(folder)
    neutral_path, expression_paths = find_blendshape_files(folder, neutral)
    # load_examples sorts the files, so rows are matched back to shapes by file stem
    examples = load_examples([neutral_path, *expression_paths.values()], reference=neutral_path.stem)
    row_of = {stem: row for row, stem in enumerate(examples.names)}
    order = [examples.reference] + [row_of[path.stem] for path in expression_paths.values()]
    vertices, faces = examples.vertices[order], examples.faces.astype(np.int32)
    is_ict = len(vertices[0]) == ICT_VERTEX_COUNT
    part = ict_parts(len(vertices[0])) if is_ict else np.full(len(vertices[0]), SKIN, np.int8)
    face_area = np.arange(*ICT_FACE_AREA) if is_ict else np.arange(len(vertices[0]))
    features = read_feature_vertices(folder, vertices[0], face_area)

    scale, shift = placement(vertices[0], features, folder)
    vertices = vertices * scale + shift
    neutral_vertices = vertices[0]
    shapes = {name: vertices[index + 1] - neutral_vertices for index, name in enumerate(expression_paths)}
    shapes = _merge_split_shapes(shapes)

    identity = Identity.from_seed(seed)
    rng = np.random.default_rng([seed, 3])
    skin = part == SKIN
    uv = np.zeros((len(neutral_vertices), 2))
    box = np.concatenate([neutral_vertices[skin, :2].min(axis=0), neutral_vertices[skin, :2].max(axis=0)])
    uv[skin] = frontal_uv(neutral_vertices[skin], box)
    textures = [skin_texture(neutral_vertices[features], box, identity, rng)]
    textures += [np.full((4, 4, 3), 0.5, np.float32)] * (len(MATERIALS) - 1)
    if is_ict:
        textures[EYE] = _ict_eye_uv(neutral_vertices, uv, identity, rng)
        textures[TEETH] = teeth_texture(rng)
        textures[CAVITY] = cavity_texture(rng)
        textures[TONGUE] = tongue_texture(rng)
        for material in (CAVITY, TONGUE, TEETH):
            # u across, v from the front to the back of the part: the cavity and tongue darken inwards
            members = part == material
            uv[members] = _depth_uv(neutral_vertices[members])
    face_part = part[faces].max(axis=1)  # where the face skin runs into a socket, the socket's material wins
    return Rig(neutral=neutral_vertices, faces=faces, shapes=shapes, uv=uv, part=part, face_part=face_part,
               textures=textures, feature_vertices=features,
               regions=face_regions(neutral_vertices, features, face_area, part if is_ict else None),
               face_plane=rigid_face_plane(neutral_vertices, faces, features, face_area), identity=None)


def _merge_split_shapes(shapes):
    """Sum halves (browInnerUp_L + _R) into the ARKit shape when the set has no whole one; keep names sorted."""
    for base in _SPLIT_SHAPES:
        halves = [f"{base}_L", f"{base}_R"]
        if all(half in shapes for half in halves) and base not in shapes:
            shapes[base] = shapes.pop(halves[0]) + shapes.pop(halves[1])
    return dict(sorted(shapes.items()))


def ict_parts(vertex_count=ICT_VERTEX_COUNT):
    """Material of every vertex of an ICT head by its part's vertex range. (n,) int8 into :data:`MATERIALS`."""
    part = np.full(vertex_count, SKIN, np.int8)
    for _, start, stop, material in ICT_PARTS:
        part[start:stop] = material
    return part


def read_feature_vertices(folder, neutral, face_area):
    """The 48 feature vertex ids of a blendshape folder, in :data:`talkmesh.core.features.FEATURE_NAMES` order.

    From ``feature_vertices.json`` (a list of 48 ids, or ``{"vertices": [...]}`` as the studio writes it) or
    from the 68 iBUG landmarks of ``vertex_indices.json`` (``idx_to_landmark_verts``) taken the face landmark
    detector's way (:func:`talkmesh.meshik.feature_vertices.features_from_ibug68`).

    Parameters
    ----------
    folder : Path
    neutral : (n, 3) float64
    face_area : (k,) int
        The vertices the points taken from the landmarks may be.

    Returns
    -------
    (48,) int64
    """
    found = feature_vertices_beside(folder, neutral, candidates=face_area)
    if found is None:
        raise InputError(folder, "has neither feature_vertices.json nor a vertex_indices.json with a 68-entry "
                                 "idx_to_landmark_verts list",
                         "add feature_vertices.json with the 48 feature vertex ids in talkmesh.core.features order")
    return found[0]


def placement(neutral, features, where):
    """Scale and shift taking a rig into the studio's frame (see the module docstring).

    Parameters
    ----------
    neutral : (n, 3) float64
    features : (48,) int
    where : str or Path
        The rig, for error messages.

    Returns
    -------
    scale : float
    shift : (3,) float64
        ``X_studio = scale * X + shift``.
    """
    points = neutral[features]
    at = {name: points[index] for index, name in enumerate(FEATURE_NAMES)}
    span = np.linalg.norm(at["left_eye_outer"] - at["right_eye_outer"])
    scale = 1.0
    if not _EYE_SPAN_CM[0] <= span <= _EYE_SPAN_CM[1]:
        for units, factor in _UNIT_SCALES.items():
            if _EYE_SPAN_CM[0] <= span * factor <= _EYE_SPAN_CM[1]:
                log.info(f"{where}: the outer eye corners are {span:g} apart, so lengths are taken as {units}")
                scale = factor
                break
        else:
            raise InputError(where, f"the outer eye corners are {span:g} units apart, which is neither cm, mm nor m",
                             "export the meshes in centimetres")
    eyes = points[:8].mean(axis=0)
    mouth = points[18:30].mean(axis=0)
    frame = "the studio needs x to the subject's left, y up and z out of the face"
    if not at["left_eye_outer"][0] > at["right_eye_outer"][0]:
        raise InputError(where, "the subject's left eye is not at larger x than the right eye", frame)
    if not eyes[1] > mouth[1] + 0.3 * span:
        raise InputError(where, "the eyes are not above the mouth along y", frame + "; export with y up")
    if not at["nose_tip"][2] > eyes[2] + 0.05 * span:
        raise InputError(where, "the nose tip is not in front of the eyes along z", frame + "; export with z forward")
    middle = 0.5 * (eyes + mouth) * scale
    shift = np.array([-middle[0], FACE_MIDDLE_Y_CM - middle[1], NOSE_TIP_Z_CM - scale * at["nose_tip"][2]])
    return scale, shift


# --- texture coordinates and textures ----------------------------------------------------------------------

def frontal_uv(vertices, box):
    """Planar frontal projection: u from x, v from y with v = 0 at the box's top.

    Parameters
    ----------
    vertices : (n, 3) float64
    box : (4,) float64
        ``x_min, y_min, x_max, y_max``.

    Returns
    -------
    (n, 2) float64
    """
    x_min, y_min, x_max, y_max = box
    return np.column_stack([(vertices[:, 0] - x_min) / (x_max - x_min), (y_max - vertices[:, 1]) / (y_max - y_min)])


def _depth_uv(vertices):
    """u across the part (x), v from its front (0) to its back (1)."""
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    extent = np.maximum(high - low, 1e-9)
    return np.column_stack([(vertices[:, 0] - low[0]) / extent[0], (high[2] - vertices[:, 2]) / extent[2]])


def _smooth_curve(points, closed, samples=200):
    """A smooth curve through points (k, 2): a cubic spline, periodic when ``closed``. (samples, 2)"""
    points = np.asarray(points, dtype=np.float64)
    if closed:
        points = np.vstack([points, points[:1]])
    spline, _ = splprep(points.T, s=0.0, per=int(closed), k=min(3, len(points) - 1))
    return np.column_stack(splev(np.linspace(0.0, 1.0, samples), spline))


def _distance_to_curve(x, y, curve):
    """Distance of texel centres (h, w) to a densely sampled curve (k, 2)."""
    distance, _ = cKDTree(curve).query(np.column_stack([x.ravel(), y.ravel()]))
    return distance.reshape(x.shape)


def skin_texture(feature_points, box, identity, rng):
    """Procedural skin over ``box``, for :func:`frontal_uv`: pores and freckles, brows, lips, eye shadow, hair.

    Parameters
    ----------
    feature_points : (48, 3) float64
        The neutral's feature points in the studio frame, which place brows, lips, eyes and hairline.
    box : (4,) float64
        ``x_min, y_min, x_max, y_max`` in cm, as given to :func:`frontal_uv`.
    identity : Identity
        Supplies ``skin_rgb``, ``lip_rgb`` and ``hair_rgb``.
    rng : numpy.random.Generator

    Returns
    -------
    (h, w, 3) float32
        BGR in [0, 1], :data:`talkmesh.studio.textures.TEXELS_PER_CM` texels per cm.
    """
    x_min, y_min, x_max, y_max = box
    shape = (int((y_max - y_min) * TEXELS_PER_CM), int((x_max - x_min) * TEXELS_PER_CM))
    v, u = (np.mgrid[0:shape[0], 0:shape[1]] + 0.5) / np.array(shape)[:, None, None]
    x, y = x_min + u * (x_max - x_min), y_max - v * (y_max - y_min)
    at = {name: feature_points[index, :2] for index, name in enumerate(FEATURE_NAMES)}

    def bgr(rgb):
        return np.asarray(rgb, dtype=np.float32)[::-1]

    fine = value_noise(rng, shape, 4) * 0.06 + value_noise(rng, shape, 10) * 0.06
    mid = value_noise(rng, shape, 30) * 0.05 + value_noise(rng, shape, 90) * 0.04
    texture = np.ones(shape + (3,), np.float32) * bgr(identity.skin_rgb) * (1.0 + fine + mid)[..., None]
    spots = cv2.GaussianBlur((value_noise(rng, shape, 3) > 2.0).astype(np.float32), (0, 0), 1.2)
    texture *= (1.0 - 0.5 * np.clip(spots, 0, 1))[..., None]  # pores and freckles: sparse small dark spots

    eye_centres = [feature_points[0:4, :2].mean(axis=0), feature_points[4:8, :2].mean(axis=0)]
    eye_half_width = 0.5 * np.linalg.norm(at["right_eye_outer"] - at["right_eye_inner"])
    mouth_centre = feature_points[18:30, :2].mean(axis=0)
    for sign, (cx, cy) in zip((-1, 1), eye_centres):
        blush = np.exp(-((x - cx - sign * 0.6) ** 2 + (y - (cy + mouth_centre[1]) / 2) ** 2) / 3.0)
        texture = texture * (1 - 0.12 * blush[..., None]) + 0.12 * blush[..., None] * bgr((0.85, 0.45, 0.45))
        socket = np.exp(-((x - cx) / (1.5 * eye_half_width)) ** 2 - ((y - cy - 0.2) / 0.9) ** 2)
        texture *= (1.0 - 0.15 * socket)[..., None]

    for names in (("right_eye_outer", "right_eye_top", "right_eye_inner"),
                  ("left_eye_inner", "left_eye_top", "left_eye_outer")):
        # the lash line along the upper lid's edge (the ICT lash strips are drawn as the skin behind them)
        curve = _smooth_curve([at[name] for name in names], closed=False)
        near = (np.abs(x - curve[:, 0].mean()) < 2.5) & (np.abs(y - curve[:, 1].mean()) < 1.5)
        distance = np.full(shape, np.inf)
        distance[near] = _distance_to_curve(x[near], y[near], curve)
        lash = smoothstep(0.09, 0.03, distance)
        texture *= (1.0 - 0.75 * lash)[..., None]

    brow_tops = []
    for names in (("right_brow_outer", "right_brow_middle", "right_brow_inner"),
                  ("left_brow_inner", "left_brow_middle", "left_brow_outer")):
        # iBUG brow points follow the brow's upper edge: the hair lies just below them
        curve = _smooth_curve([at[name] - (0.0, 0.2) for name in names], closed=False)
        brow_tops.append(curve[:, 1].max() + 0.2)
        inner = at[names[2] if names[0].startswith("right") else names[0]]
        along = np.clip(np.abs(x - inner[0]) / max(np.ptp(curve[:, 0]), 1e-6), 0, 1)
        thickness = 0.32 - 0.16 * along
        strands = value_noise(rng, shape, 3) * 0.5 + 0.5
        hair = smoothstep(thickness, thickness * 0.55, _distance_to_curve(x, y, curve))
        hair *= np.clip(0.55 + strands * 0.6, 0, 1)
        texture = texture * (1 - hair[..., None]) + hair[..., None] * bgr(identity.hair_rgb)

    outer_lip = feature_points[18:30, :2]
    lip_curve = _smooth_curve(outer_lip, closed=True)
    inside = np.zeros(shape, np.uint8)
    texel_curve = np.column_stack([(lip_curve[:, 0] - x_min) / (x_max - x_min) * shape[1],
                                   (y_max - lip_curve[:, 1]) / (y_max - y_min) * shape[0]])
    cv2.fillPoly(inside, [np.round(texel_curve * 16).astype(np.int32)], 1, lineType=cv2.LINE_AA, shift=4)
    # the lips roll into the mouth behind the contour; their inner faces project inside it too
    lips = cv2.GaussianBlur(inside.astype(np.float32), (0, 0), 0.06 * TEXELS_PER_CM)
    creases = cv2.resize(rng.standard_normal((8, max(shape[1] // 3, 2))).astype(np.float32), (shape[1], shape[0]),
                         interpolation=cv2.INTER_CUBIC)
    lip_colour = bgr(identity.lip_rgb) * (1.0 + 0.07 * creases + 0.5 * fine)[..., None]
    texture = texture * (1 - lips[..., None]) + lips[..., None] * lip_colour
    corners = sum(np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / 0.08)
                  for cx, cy in (at["lip_outer_right_corner"], at["lip_outer_left_corner"]))
    texture *= (1.0 - 0.35 * corners)[..., None]

    half_width = 0.5 * np.linalg.norm(at["left_cheek"] - at["right_cheek"])
    hairline = max(brow_tops) + 4.8 - 1.2 * (x / half_width) ** 2
    sides = smoothstep(1.05, 1.2, np.abs(x) / half_width) * smoothstep(eye_centres[0][1], eye_centres[0][1] + 2.0, y)
    hair = np.maximum(smoothstep(hairline - 0.15, hairline + 0.35, y), sides)
    streaks = cv2.resize(rng.standard_normal((max(shape[0] // 2, 2), 40)).astype(np.float32), (shape[1], shape[0]),
                         interpolation=cv2.INTER_CUBIC)
    hair_colour = bgr(identity.hair_rgb) * (1.0 + 0.25 * streaks + 0.4 * fine)[..., None]
    texture = texture * (1 - hair[..., None]) + hair[..., None] * hair_colour
    return np.clip(texture, 0.0, 1.0).astype(np.float32)


def teeth_texture(rng, size=(64, 256)):
    """Ivory with a little noise: the ICT teeth are real geometry, so the texture draws no gaps. BGR float32."""
    # a little darker than clean enamel: without shadows, teeth behind barely parted lips would glare
    texture = np.ones(size + (3,), np.float32) * np.float32([0.62, 0.72, 0.76])
    texture *= (1 + 0.05 * value_noise(rng, size, 8))[..., None]
    return np.clip(texture, 0, 1).astype(np.float32)


def _ict_eye_uv(vertices, uv, identity, rng):
    """Project the eye texture onto each ICT eyeball and its overlays along the cornea; returns the texture.

    Fills ``uv`` in place for every eye-material vertex of each side.
    """
    radii = []
    for side, (start, stop) in _ICT_SCLERA.items():
        shell = vertices[start:stop]
        # least-squares sphere: |p|^2 = 2 c.p + (r^2 - |c|^2)
        solution = np.linalg.lstsq(np.column_stack([2 * shell, np.ones(len(shell))]), (shell ** 2).sum(axis=1),
                                   rcond=None)[0]
        centre = solution[:3]
        radius = float(np.sqrt(solution[3] + centre @ centre))
        distance = np.linalg.norm(shell - centre, axis=1)
        cornea = shell[distance > np.median(distance) + 0.05]  # the bulge in front of the iris
        axis = cornea.mean(axis=0) - centre
        axis /= np.linalg.norm(axis)
        across = np.cross([0.0, 1.0, 0.0], axis)
        across /= np.linalg.norm(across)
        up = np.cross(axis, across)
        members = np.concatenate([np.arange(a, b) for name, a, b, material in ICT_PARTS
                                  if material == EYE and name.endswith(side)])
        offsets = vertices[members] - centre
        # the procedural eye texture's uv: 0.5 + 0.5 * (x, -y) / (radius * sin 105 deg) on its eyeball
        reach = radius * np.sin(np.radians(105.0))
        uv[members] = 0.5 + 0.5 * np.column_stack([offsets @ across, -(offsets @ up)]) / reach
        radii.append(radius)
    return eye_texture(SimpleNamespace(identity=identity, eyeball_radius=float(np.mean(radii))), rng)


# --- regions and the face plane ----------------------------------------------------------------------------

def face_regions(vertices, features, face_area, part=None):
    """Vertex ids of ``lips``, ``left_eye``, ``right_eye``, ``mouth`` and ``face``, placed by the feature points.

    Parameters
    ----------
    vertices : (n, 3) float64
    features : (48,) int
    face_area : (k,) int
        The face's skin; ``face`` is this set, the others are taken from it.
    part : (n,) int8, optional
        ICT materials: teeth, gums and tongue join ``mouth``, each eye's eyeball, overlays and lashes its eye.

    Returns
    -------
    dict of str to (k,) int64
    """
    points = vertices[features, :2]
    x, y = vertices[:, 0], vertices[:, 1]
    on_face = np.zeros(len(vertices), bool)
    on_face[face_area] = True
    lip_curve = _smooth_curve(points[18:30], closed=True)
    contour = lip_curve.astype(np.float32).reshape(-1, 1, 2)
    candidates = np.flatnonzero(on_face & (np.abs(x - points[18:30, 0].mean()) < np.ptp(points[18:30, 0])))
    # signed distance (cm) to the outer lip contour, positive inside
    signed = np.array([cv2.pointPolygonTest(contour, (float(x[i]), float(y[i])), True) for i in candidates])
    lips = np.zeros(len(vertices), bool)
    lips[candidates[signed > -0.1]] = True
    mouth_centre = points[18:30].mean(axis=0)
    mouth_half_width = 0.5 * np.ptp(points[18:30, 0])
    mouth = on_face & (((x - mouth_centre[0]) / (mouth_half_width + 1.0)) ** 2
                       + ((y - mouth_centre[1]) / 2.0) ** 2 < 1.0)
    regions = {"lips": lips, "mouth": mouth | lips}
    if part is not None:
        regions["mouth"] |= np.isin(part, (TEETH, TONGUE))
    for name, eye in (("right_eye", points[0:4]), ("left_eye", points[4:8])):
        cx, cy = eye.mean(axis=0)
        half_width = 0.5 * np.ptp(eye[:, 0])
        regions[name] = on_face & (((x - cx) / (half_width + 0.5)) ** 2 + ((y - cy) / 1.1) ** 2 < 1.0)
        if part is not None:
            side = name.split("_")[0]
            ids = [np.arange(a, b) for part_name, a, b, material in ICT_PARTS
                   if (material == EYE or part_name.startswith("eyelashes")) and part_name.endswith(side)]
            regions[name][np.concatenate(ids)] = True
    regions["face"] = on_face
    return {name: np.flatnonzero(mask) for name, mask in regions.items()}


def rigid_face_plane(vertices, faces, features, face_area):
    """Least-squares plane through forehead, temples, upper cheeks and nose bridge: what a head tracker holds.

    Face-area vertices above the nose wings and below the hairline, inside the cheeks, facing the camera,
    away from the eyes. (ICT's own ``idx_to_rigid_verts`` lie on the skull and sockets, not the face.)

    Returns
    -------
    (2, 3) float64
        A point on the plane and its unit normal (z > 0).
    """
    points = vertices[features]
    at = {name: points[index] for index, name in enumerate(FEATURE_NAMES)}
    x, y = vertices[:, 0], vertices[:, 1]
    normals = vertex_normals(vertices, faces)
    chosen = np.zeros(len(vertices), bool)
    chosen[face_area] = True
    top = points[8:14, 1].max() + 4.0
    cheek = 0.85 * 0.5 * abs(at["left_cheek"][0] - at["right_cheek"][0])
    chosen &= (y > max(at["nose_right_wing"][1], at["nose_left_wing"][1])) & (y < top) & (np.abs(x) < cheek)
    chosen &= normals[:, 2] > 0.3
    for eye in (points[0:4], points[4:8]):
        cx, cy = eye[:, :2].mean(axis=0)
        half_width = 0.5 * np.ptp(eye[:, 0])
        chosen &= ((x - cx) / (half_width + 0.7)) ** 2 + ((y - cy) / 1.2) ** 2 > 1.0
    return fit_plane(vertices[chosen])
