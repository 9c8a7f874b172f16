"""Open an exported BVH or GLB in Blender (headless) and compare its joints with the clip's.

Not part of the test run (Blender is not installed by the project); how "opens in Blender" was checked:

    blender -b --factory-startup --python web/src/io/blender_check.py -- CLIP.bvh|CLIP.glb JOINTS.json

JOINTS.json: {"frames": T, "fps": 20, "joints": [T*22*3 floats, metres, Y up]} in the skeleton order.
Prints one line `RESULT {...}` with the largest joint distance in millimetres.
"""

import builtins
import json
import math
import sys

import bpy  # type: ignore[import-not-found]

# The exporters' joint names (Mixamo's), in the skeleton file's joint order.
NAMES = (
    "Hips", "LeftUpLeg", "RightUpLeg", "Spine", "LeftLeg", "RightLeg", "Spine1", "LeftFoot", "RightFoot",
    "Spine2", "LeftToeBase", "RightToeBase", "Neck", "LeftShoulder", "RightShoulder", "Head", "LeftArm",
    "RightArm", "LeftForeArm", "RightForeArm", "LeftHand", "RightHand",
)  # fmt: skip

_open = builtins.open


def _open_without_u(file, mode="r", *args, **kwargs):  # type: ignore[no-untyped-def]
    # Debian 12's Blender 3.4 BVH importer opens files with mode 'rU', which Python 3.11 refuses.
    return _open(file, mode.replace("U", ""), *args, **kwargs)


def main() -> None:
    path, joints_path = sys.argv[sys.argv.index("--") + 1 :][:2]
    ref = json.loads(_open(joints_path).read())
    frames, fps, joints = ref["frames"], ref.get("fps", 20), ref["joints"]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    builtins.open = _open_without_u
    if path.endswith(".bvh"):
        bpy.ops.import_anim.bvh(filepath=path, global_scale=0.01, axis_forward="-Z", axis_up="Y")
    else:
        import numpy

        numpy.bool = bool  # type: ignore[attr-defined]  # Blender 3.4's glTF add-on uses np.bool (numpy < 1.24)
        bpy.ops.import_scene.gltf(filepath=path)
    scene = bpy.context.scene
    arm = next(o for o in scene.objects if o.type == "ARMATURE")
    worst = 0.0
    for t in range(frames):
        if path.endswith(".bvh"):
            scene.frame_set(int(scene.frame_start) + t)  # one BVH frame per scene frame
        else:
            f = t * scene.render.fps / fps  # glTF keys are in seconds
            scene.frame_set(int(math.floor(f)), subframe=f % 1)
        for j, name in enumerate(NAMES):
            p = arm.matrix_world @ arm.pose.bones[name].head
            ours = (p.x, p.z, -p.y)  # Blender is Z up with -Y forward
            worst = max(worst, math.dist(ours, joints[(t * 22 + j) * 3 : (t * 22 + j) * 3 + 3]))
    print("RESULT", json.dumps({"file": path, "frames": frames, "max_joint_error_mm": round(worst * 1000, 4)}))


main()
