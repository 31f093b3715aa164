#!/usr/bin/env bash
# Blender's Python module (bpy 4.5 LTS) in its own environment, tools/blender/venv: bpy needs numpy < 2,
# talkmesh numpy 2. talkmesh finds it there (or at TALKMESH_BLENDER_PYTHON / export.blender_python).
set -euo pipefail
cd "$(dirname "$0")"
if venv/bin/python -I -c "import bpy, sys; sys.exit(bpy.app.version_string != '4.5.17 LTS')" 2>/dev/null; then
    echo "Blender 4.5.17 already in tools/blender/venv"; exit 0
fi
python -m venv venv
venv/bin/python -m pip install --quiet --upgrade pip
venv/bin/python -m pip install --quiet -r requirements.txt
venv/bin/python -I -c "import bpy; print('Blender', bpy.app.version_string, 'in', __import__('sys').prefix)"
