"""What several test modules share that is not a fixture: small synthetic meshes and the rig as the workflow
prepares it. Tests import from here (``from helpers.meshes import wavy_grid``), never from each other."""
