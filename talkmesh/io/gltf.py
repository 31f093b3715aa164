"""glTF 2.0 binary (``.glb``): a neutral mesh with morph targets and a weights animation.

The file holds one node with one mesh: the neutral face (positions, smooth normals, triangles), the example
meshes as morph targets (position offsets; stored sparse when most vertices do not move), their names in
``mesh.extras.targetNames`` (the convention Blender, three.js and Babylon.js read), and one animation whose
sampler drives the node's morph weights, one key per video frame at ``k / fps`` seconds.

glTF's unit is the metre, +y up, the front facing +z: the rig's frame (y up, z toward the viewer) already
is that, so positions are only scaled by ``meters_per_unit`` (0.01 for the rig's centimetres).
"""
import json
import shutil
import subprocess
from pathlib import Path

import numpy as np

from talkmesh.core.errors import InputError
from talkmesh.io.atomic import atomic_path

_FLOAT, _UNSIGNED_SHORT, _UNSIGNED_INT = 5126, 5123, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
VALIDATOR_SCRIPT = Path(__file__).resolve().parents[2] / "tools" / "gltf_validate.js"


class _Blob:
    """The binary chunk, built one 4-byte-aligned buffer view at a time."""

    def __init__(self, pygltflib):
        self.pygltflib = pygltflib
        self.parts, self.length, self.views = [], 0, []

    def add(self, array, target=None):
        data = np.ascontiguousarray(array).tobytes()
        view = self.pygltflib.BufferView(buffer=0, byteOffset=self.length, byteLength=len(data))
        if target is not None:
            view.target = target
        self.parts.append(data)
        self.length += len(data)
        padding = -self.length % 4
        if padding:
            self.parts.append(b"\0" * padding)
            self.length += padding
        self.views.append(view)
        return len(self.views) - 1

    def bytes(self):
        return b"".join(self.parts)


def vertex_normals(vertices, faces):
    """Area-weighted unit vertex normals (:func:`talkmesh.core.geometry.vertex_normals`); vertices on no triangle get +z,
    since glTF wants a unit normal everywhere.

    Returns
    -------
    (n, 3) float32
    """
    from talkmesh.core.geometry import vertex_normals as area_weighted_normals

    normals = area_weighted_normals(np.asarray(vertices, dtype=np.float64), faces)
    normals[np.linalg.norm(normals, axis=1) == 0] = (0.0, 0.0, 1.0)
    return normals.astype(np.float32)


def write_glb(path, neutral, faces, targets, target_names, weights, fps, interpolation="LINEAR",
              meters_per_unit=0.01, name="Face", sparse=True):
    """Write the neutral mesh, its morph targets and a morph-weights animation as a ``.glb``.

    Parameters
    ----------
    path : str or Path
        The ``.glb`` to write (atomically).
    neutral : (n, 3) float
        Neutral vertex positions in rig units.
    faces : (m, 3) int
        Triangles.
    targets : (k, n, 3) float
        Morph target offsets from the neutral (example minus neutral), rig units.
    target_names : sequence of k str
        Written to ``mesh.extras.targetNames``.
    weights : (T, k) float
        Morph weights per video frame.
    fps : float
        Video frame rate; frame ``t`` is keyed at ``t / fps`` seconds.
    interpolation : {"LINEAR", "STEP"}
        How players fill in between frames.
    meters_per_unit : float
        Scale from rig units to glTF's metres.
    name : str
        Name of the node and the mesh.
    sparse : bool
        Store a target as a sparse accessor when fewer than 3/4 of its vertices move (exact zeros stay zero).

    Returns
    -------
    int
        Size of the written file in bytes.
    """
    import pygltflib as g

    neutral = np.asarray(neutral, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    targets = np.asarray(targets, dtype=np.float64)
    weights = np.asarray(weights, dtype=np.float64)
    target_names = [str(target_name) for target_name in target_names]
    vertex_count = len(neutral)
    if neutral.ndim != 2 or neutral.shape[1] != 3:
        raise ValueError(f"neutral must be (n, 3), got {neutral.shape}")
    if targets.ndim != 3 or targets.shape[1:] != neutral.shape:
        raise ValueError(f"targets must be (k, {vertex_count}, 3), got {targets.shape}")
    if weights.ndim != 2 or weights.shape[1] != len(targets) or len(target_names) != len(targets):
        raise ValueError(f"weights {weights.shape} and {len(target_names)} names must match {len(targets)} targets")
    if len(weights) == 0:
        raise ValueError("weights must have at least one frame")
    if faces.ndim != 2 or faces.shape[1] != 3 or faces.min() < 0 or faces.max() >= vertex_count:
        raise ValueError(f"faces must be (m, 3) ids below {vertex_count}")
    for label, array in (("neutral", neutral), ("targets", targets), ("weights", weights)):
        if not np.isfinite(array).all():
            raise InputError(path, f"the {label} hold NaN or infinity", "rerun the fit that produced them")
    if interpolation not in ("LINEAR", "STEP"):
        raise ValueError(f"interpolation must be LINEAR or STEP, got {interpolation!r}")
    if not fps > 0:
        raise ValueError(f"fps must be positive, got {fps}")

    blob = _Blob(g)
    accessors = []

    def add_accessor(array, component, kind, target=None, bounds=False):
        view = blob.add(array, target)
        accessor = g.Accessor(bufferView=view, componentType=component, count=len(array), type=kind)
        if bounds:
            values = array.reshape(len(array), -1)
            accessor.min, accessor.max = values.min(axis=0).tolist(), values.max(axis=0).tolist()
        accessors.append(accessor)
        return len(accessors) - 1

    positions = (neutral * meters_per_unit).astype(np.float32)
    attributes = g.Attributes(POSITION=add_accessor(positions, _FLOAT, g.VEC3, _ARRAY_BUFFER, bounds=True),
                              NORMAL=add_accessor(vertex_normals(neutral, faces), _FLOAT, g.VEC3, _ARRAY_BUFFER))
    index_type, index_component = (np.uint16, _UNSIGNED_SHORT) if vertex_count < 65535 else (np.uint32, _UNSIGNED_INT)
    indices = add_accessor(faces.astype(index_type).ravel(), index_component, g.SCALAR, _ELEMENT_ARRAY_BUFFER)

    morph_targets = []
    for offsets in targets:
        offsets = (offsets * meters_per_unit).astype(np.float32)
        moving = np.flatnonzero(offsets.any(axis=1))
        if sparse and len(moving) < 0.75 * vertex_count:
            # min and max cover every element, the implicit zeros included: they are taken over the dense offsets
            accessor = g.Accessor(componentType=_FLOAT, count=vertex_count, type=g.VEC3,
                                  min=offsets.min(axis=0).tolist(), max=offsets.max(axis=0).tolist())
            accessor.byteOffset = None  # no bufferView: the offset must be absent, not 0
            if len(moving):
                sparse_type, sparse_component = ((np.uint16, _UNSIGNED_SHORT) if vertex_count < 65535
                                                 else (np.uint32, _UNSIGNED_INT))
                accessor.sparse = g.Sparse(
                    count=len(moving),
                    indices=g.AccessorSparseIndices(bufferView=blob.add(moving.astype(sparse_type)),
                                                    componentType=sparse_component),
                    values=g.AccessorSparseValues(bufferView=blob.add(offsets[moving])))
            accessors.append(accessor)
            morph_targets.append(g.Attributes(POSITION=len(accessors) - 1))
        else:
            morph_targets.append(g.Attributes(POSITION=add_accessor(offsets, _FLOAT, g.VEC3, _ARRAY_BUFFER,
                                                                    bounds=True)))

    times = (np.arange(len(weights)) / float(fps)).astype(np.float32)
    time_accessor = add_accessor(times, _FLOAT, g.SCALAR, bounds=True)
    weight_accessor = add_accessor(weights.astype(np.float32).ravel(), _FLOAT, g.SCALAR)

    skin = g.Material(name="Skin", doubleSided=False, pbrMetallicRoughness=g.PbrMetallicRoughness(
        baseColorFactor=[0.80, 0.64, 0.56, 1.0], metallicFactor=0.0, roughnessFactor=0.6))
    primitive = g.Primitive(attributes=attributes, indices=indices, mode=g.TRIANGLES, targets=morph_targets,
                            material=0)
    mesh = g.Mesh(name=name, primitives=[primitive], weights=[0.0] * len(targets),
                  extras={"targetNames": target_names})
    animation = g.Animation(
        name=f"{name}Speech",
        samplers=[g.AnimationSampler(input=time_accessor, output=weight_accessor, interpolation=interpolation)],
        channels=[g.AnimationChannel(sampler=0, target=g.AnimationChannelTarget(node=0, path="weights"))])
    data = blob.bytes()
    document = g.GLTF2(
        asset=g.Asset(version="2.0", generator="talkmesh"),
        scene=0, scenes=[g.Scene(nodes=[0])], nodes=[g.Node(name=name, mesh=0)], meshes=[mesh],
        accessors=accessors, bufferViews=blob.views, buffers=[g.Buffer(byteLength=len(data))],
        animations=[animation], materials=[skin],
        extras={"framesPerSecond": float(fps), "frameCount": len(weights)})
    document.set_binary_blob(data)
    with atomic_path(path) as temporary:
        document.save_binary(str(temporary))
        size = temporary.stat().st_size
    return size


def read_glb(path):
    """Read back what :func:`write_glb` wrote.

    Returns
    -------
    dict
        ``neutral (n, 3)``, ``faces (m, 3)``, ``targets (k, n, 3)``, all in metres as stored;
        ``target_names``; ``times_s (T,)``; ``weights (T, k)``; ``interpolation``.
    """
    import pygltflib as g

    document = g.GLTF2().load_binary(str(path))
    data = document.binary_blob()

    def view_array(view_index, dtype, count, width):
        view = document.bufferViews[view_index]
        return np.frombuffer(data, dtype=dtype, count=count * width, offset=view.byteOffset or 0).reshape(count, width)

    def accessor_array(index):
        accessor = document.accessors[index]
        dtype = {_FLOAT: np.float32, _UNSIGNED_SHORT: np.uint16, _UNSIGNED_INT: np.uint32}[accessor.componentType]
        width = {g.SCALAR: 1, g.VEC3: 3}[accessor.type]
        if accessor.bufferView is not None:
            values = view_array(accessor.bufferView, dtype, accessor.count, width).copy()
        else:
            values = np.zeros((accessor.count, width), dtype=dtype)
        if accessor.sparse is not None:
            sparse = accessor.sparse
            ids_dtype = {_UNSIGNED_SHORT: np.uint16, _UNSIGNED_INT: np.uint32}[sparse.indices.componentType]
            ids = view_array(sparse.indices.bufferView, ids_dtype, sparse.count, 1).ravel()
            values[ids] = view_array(sparse.values.bufferView, dtype, sparse.count, width)
        return values

    primitive = document.meshes[0].primitives[0]
    sampler = document.animations[0].samplers[0]
    targets = np.stack([accessor_array(target["POSITION"] if isinstance(target, dict) else target.POSITION)
                        for target in primitive.targets])
    times = accessor_array(sampler.input).ravel()
    return {"neutral": accessor_array(primitive.attributes.POSITION),
            "faces": accessor_array(primitive.indices).reshape(-1, 3).astype(np.int64),
            "targets": targets,
            "target_names": list(document.meshes[0].extras["targetNames"]),
            "times_s": times,
            "weights": accessor_array(sampler.output).reshape(len(times), len(targets)),
            "interpolation": sampler.interpolation}


def find_validator(script=VALIDATOR_SCRIPT):
    """The command that runs the Khronos glTF-Validator, or None when Node.js or the npm package is missing.

    Returns
    -------
    list of str or None
        ``["node", script]``; the package must be installed beside the script (``npm install gltf-validator`` in
        ``tools/``).
    """
    node = shutil.which("node")
    if node is None or not Path(script).is_file():
        return None
    probe = subprocess.run([node, "-e", "require.resolve('gltf-validator')"], cwd=Path(script).parent,
                           capture_output=True, text=True)
    return [node, str(script)] if probe.returncode == 0 else None


def validate_glb(path, script=VALIDATOR_SCRIPT):
    """Run the Khronos glTF-Validator on a file.

    Returns
    -------
    dict
        The validator's ``issues`` summary: ``numErrors``, ``numWarnings``, ``numInfos``, ``numHints`` and
        ``messages`` (each with ``code``, ``message``, ``severity``, ``pointer``).

    Raises
    ------
    RuntimeError
        When Node.js or the ``gltf-validator`` package is not installed.
    """
    command = find_validator(script)
    if command is None:
        raise RuntimeError("the Khronos glTF-Validator needs Node.js and `npm install gltf-validator` in tools/")
    run = subprocess.run([*command, str(path)], capture_output=True, text=True)
    try:
        report = json.loads(run.stdout)
    except json.JSONDecodeError:
        raise RuntimeError(f"gltf-validator failed on {path}: {run.stderr.strip() or run.stdout.strip()}") from None
    return report["issues"]
