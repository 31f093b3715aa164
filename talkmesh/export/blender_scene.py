"""The Blender side of :mod:`talkmesh.export.blender`: run by Blender's own Python (``bpy``), never imported by talkmesh.

Blender's Python module needs numpy < 2 and lives in its own environment (``tools/blender``), so this file
imports nothing of talkmesh: :mod:`talkmesh.export.blender` runs it as ``python -I blender_scene.py REQUEST.json``
and reads back the JSON (and ``.npy`` arrays) it writes. Two requests:

``inspect``
    Import a ``.glb``, a USD stage or an FBX into an empty scene as an artist would (``import_scene.gltf``,
    ``wm.usd_import``, ``import_scene.fbx``), or open a ``.blend``, and report what Blender made of it: the scene's frame range and rate, the animation's
    key frames, and the evaluated mesh (modifiers and shape keys applied) at chosen frames, in Blender's
    world frame and in the object's own frame.
``build``
    Import a ``.glb`` (neutral mesh, shape keys, weights animation), put its keys on the scene's whole frames at
    the video rate, add the speech audio as a sound strip (packed into the file), save a ``.blend``, and export
    FBX (shape keys and their animation, baked).
"""
import json
import sys
from fractions import Fraction
from pathlib import Path

import bpy
import numpy as np


def empty_scene():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.preferences.filepaths.save_version = 0  # no .blend1 backup beside the file written
    return bpy.context.scene


def sound_strips(scene):
    editor = scene.sequence_editor
    if editor is None:
        return []
    strips = getattr(editor, "strips", None) or editor.sequences
    return [{"frame_start": strip.frame_start, "packed": strip.sound.packed_file is not None,
             "duration_frames": strip.frame_final_duration} for strip in strips if strip.type == "SOUND"]


def set_frame_rate(scene, fps):
    """Blender keeps a rate as an integer over a base: 29.97 is 30 / 1.001, as its own NTSC preset."""
    nominal = max(int(round(fps)), 1)
    scene.render.fps = nominal
    scene.render.fps_base = nominal / fps


def scene_rate(scene):
    return scene.render.fps / scene.render.fps_base


def mesh_objects():
    return [obj for obj in bpy.data.objects if obj.type == "MESH"]


def shape_key_curves(obj):
    """The F-curves that animate an object's shape keys (Blender 4.4+ keeps them in action slots)."""
    keys = obj.data.shape_keys
    if keys is None or keys.animation_data is None or keys.animation_data.action is None:
        return []
    action = keys.animation_data.action
    curves = list(getattr(action, "fcurves", []) or [])
    if not curves and hasattr(action, "layers"):
        for layer in action.layers:
            for strip in layer.strips:
                for bag in strip.channelbags:
                    curves += list(bag.fcurves)
    return curves


def key_frames(obj):
    curves = shape_key_curves(obj)
    return [point.co[0] for point in curves[0].keyframe_points] if curves else []


def evaluated_vertices(obj, scene, frame):
    """World and object-frame positions (n, 3) float32 of the evaluated mesh at a (fractional) frame."""
    whole = int(np.floor(frame))
    scene.frame_set(whole, subframe=float(frame - whole))
    depsgraph = bpy.context.evaluated_depsgraph_get()
    evaluated = obj.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    local = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
    mesh.vertices.foreach_get("co", local)
    evaluated.to_mesh_clear()
    local = local.reshape(-1, 3)
    matrix = np.array(evaluated.matrix_world, dtype=np.float64)
    world = (local.astype(np.float64) @ matrix[:3, :3].T + matrix[:3, 3]).astype(np.float32)
    return world, local, matrix


def inspect(request):
    path = Path(request["path"])
    scene = empty_scene()
    if request.get("scene_fps"):
        set_frame_rate(scene, request["scene_fps"])
    suffix = path.suffix.lower()
    if suffix == ".blend":
        bpy.ops.wm.open_mainfile(filepath=str(path))
        scene = bpy.context.scene
    elif suffix == ".fbx":
        bpy.ops.import_scene.fbx(filepath=str(path))
    elif suffix in (".glb", ".gltf"):
        bpy.ops.import_scene.gltf(filepath=str(path))
    else:
        bpy.ops.wm.usd_import(filepath=str(path), set_frame_range=True)
    objects = mesh_objects()
    if len(objects) != 1:
        raise SystemExit(f"{path}: Blender made {len(objects)} mesh objects of it, expected one")
    obj = objects[0]
    keys = key_frames(obj)
    frames = request["frames"] if not request.get("at_keys") else [keys[index] for index in request["frames"]]
    out = Path(request["out"])
    result = {"blender": bpy.app.version_string, "object": obj.name,
              "modifiers": [modifier.type for modifier in obj.modifiers],
              "shape_keys": [block.name for block in obj.data.shape_keys.key_blocks] if obj.data.shape_keys else [],
              "scene_fps": scene.render.fps, "scene_fps_base": scene.render.fps_base, "scene_rate": scene_rate(scene),
              "frame_start": scene.frame_start, "frame_end": scene.frame_end, "key_frames": keys,
              "evaluated_frames": frames, "vertex_count": len(obj.data.vertices),
              "sound_strips": sound_strips(scene)}
    world, local = [], []
    for frame in frames:
        world_vertices, local_vertices, matrix = evaluated_vertices(obj, scene, frame)
        world.append(world_vertices)
        local.append(local_vertices)
    result["matrix_world"] = matrix.tolist()
    np.save(out.with_name(out.stem + "_world.npy"), np.stack(world))
    np.save(out.with_name(out.stem + "_local.npy"), np.stack(local))
    out.write_text(json.dumps(result))


def add_sound_strip(scene, audio_path):
    editor = scene.sequence_editor or scene.sequence_editor_create()
    strips = getattr(editor, "strips", None) or editor.sequences
    strip = strips.new_sound("speech", str(audio_path), channel=1, frame_start=scene.frame_start)
    strip.sound.pack()
    return strip


def build(request):
    fps = float(Fraction(request["fps"]).limit_denominator(100000)) if isinstance(request["fps"], str) \
        else float(request["fps"])
    scene = empty_scene()
    set_frame_rate(scene, fps)
    bpy.ops.import_scene.gltf(filepath=str(request["glb"]))
    objects = mesh_objects()
    if len(objects) != 1:
        raise SystemExit(f"{request['glb']}: Blender made {len(objects)} mesh objects of it, expected one")
    obj = objects[0]
    # The glTF add-on turns seconds into frames with fps * fps_base (Blender 4.5), which at 29.97 (30 / 1.001)
    # is 30.03: every key lands 0.2 % late. Key k is frame k of the video, so it is put there.
    frame_count = 0
    for curve in shape_key_curves(obj):
        points = curve.keyframe_points
        for index, point in enumerate(points):
            offset = index - point.co[0]
            point.co[0] = index
            point.handle_left[0] += offset
            point.handle_right[0] += offset
        curve.update()
        frame_count = max(frame_count, len(points))
    scene.frame_start, scene.frame_end = 0, max(frame_count - 1, 0)
    if request.get("audio"):
        add_sound_strip(scene, request["audio"])
    result = {"blender": bpy.app.version_string, "frames": frame_count, "scene_rate": scene_rate(scene),
              "shape_keys": len(obj.data.shape_keys.key_blocks) - 1 if obj.data.shape_keys else 0}
    if request.get("blend"):
        bpy.ops.wm.save_as_mainfile(filepath=str(request["blend"]), compress=True, copy=True)
    if request.get("fbx"):
        bpy.ops.export_scene.fbx(filepath=str(request["fbx"]), object_types={"MESH"}, bake_anim=True,
                                 bake_anim_use_all_actions=False, bake_anim_use_nla_strips=False,
                                 bake_anim_simplify_factor=0.0, add_leaf_bones=False, use_mesh_modifiers=False,
                                 apply_scale_options="FBX_SCALE_UNITS")
    Path(request["out"]).write_text(json.dumps(result))


if __name__ == "__main__":
    command = json.loads(Path(sys.argv[1]).read_text())
    {"inspect": inspect, "build": build}[command["action"]](command)
