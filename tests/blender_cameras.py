# tests/blender_cameras.py: the cameras of tests/e2e_blender.sh's camera check, built in
# Blender and saved as OUT/NAME.blend, each with a small particle system (the exporter needs
# one) and the camera NAME below. For each, OUT/NAME.proj holds 27 fixed points around the
# camera's target, in our Y-up frame, and Blender's own projection of each point that is in
# front of the camera (bpy_extras' world_to_camera_view, at frame PROJ): "x y z px py" in
# pixels of the rendered size (resolution x percentage / 100, Blender's integer arithmetic), x
# right and y down from the image's top-left corner.
# usage: blender -b --factory-startup --python-exit-code 1 --python tests/blender_cameras.py -- OUT
# (without --python-exit-code, Blender exits 0 after a Python error)
import math
import os
import sys

import bpy
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Euler, Vector

# name: the camera's settings; "proj" is the frame projected (default 1), "save" the frame the
# .blend is saved at (default 1).
CASES = {
    # sensor fit AUTO: the sensor width spans the larger side, the width here...
    "auto_wide": dict(res=(320, 180), lens=35.0, roll=15),
    # ... and the height here
    "auto_tall": dict(res=(180, 320), lens=35.0, roll=-20),
    "horizontal_tall": dict(res=(200, 300), fit="HORIZONTAL", sw=30.0, sh=40.0, roll=5),
    "vertical_wide": dict(res=(300, 200), fit="VERTICAL", sw=10.0, sh=20.0, lens=30.0, roll=-8),
    # 1500 x 29 % is 435 px in Blender's integer arithmetic, 434 with a float percentage
    "percent": dict(res=(1500, 1000), pct=29, lens=28.0),
    # a rotated, uniformly scaled parent and a camera of its own non-uniform scale: no shear
    "rig": dict(parent=dict(loc=(1, 2, 0.5), rot=(0.2, 0.1, 0.7), scale=(2, 2, 2)), scale=(1, 2, 0.5), roll=25),
    # moves over frames 1-4 and holds still after; saved at frame 1, exported over 5-6
    "held": dict(move=(0, 3, 1), proj=5),
    # moves over frames 1-4 (exported there: refused)
    "moving": dict(move=(0, 3, 1)),
    "mirrored": dict(scale=(-1, 1, 1)),
    # a parent's non-uniform scale under the camera's rotation shears the camera
    "sheared": dict(parent=dict(loc=(1, 2, 0.5), rot=(0.2, 0.1, 0.7), scale=(1, 3, 0.5)), roll=20),
    "shifted": dict(shift=(0.1, 0.0)),
    "ortho": dict(type="ORTHO"),
    # the scene's active camera is an empty
    "empty": dict(empty=True),
    # parented to an empty that moves over frames 1-4 and holds still after; exported over 5-6
    "parent_moving": dict(parent=dict(loc=(1, 2, 0.5), rot=(0.2, 0.1, 0.7), scale=(1, 1, 1), move=(0, 2, 1)),
                          proj=5),
    # turns over frames 1-4, its position held (exported there: refused, naming the view)
    "turning": dict(turn=20),
    # depth of field at f/1.4 focused at 3 m, the particles at about 10 m: exported, with a
    # warning, every point where Blender puts it
    "dof": dict(dof=(1.4, 3.0)),
    # a clip range that ends before the particles: exported, with a warning
    "clipped": dict(clip=(0.1, 5.0)),
    # a cropped render border: Blender's image is a part of the frame (refused)
    "border": dict(border=True),
}


def build(name, c, out):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = c.get("res", (200, 120))
    scene.render.resolution_percentage = c.get("pct", 100)
    scene.frame_start, scene.frame_end = 1, 6
    mesh = bpy.data.meshes.new("emitter")
    mesh.from_pydata([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], [], [(0, 1, 2, 3)])
    emitter = bpy.data.objects.new("Emitter", mesh)
    scene.collection.objects.link(emitter)
    emitter.modifiers.new("smoke", 'PARTICLE_SYSTEM')
    ps = emitter.particle_systems[0].settings
    ps.count, ps.frame_start, ps.frame_end, ps.lifetime = 4, 1, 1, 500
    data = bpy.data.cameras.new("Cam")
    data.type = c.get("type", "PERSP")
    data.lens = c.get("lens", 50.0)
    data.sensor_fit = c.get("fit", "AUTO")
    data.sensor_width, data.sensor_height = c.get("sw", 36.0), c.get("sh", 24.0)
    data.shift_x, data.shift_y = c.get("shift", (0.0, 0.0))
    if "dof" in c:
        data.dof.use_dof = True
        data.dof.aperture_fstop, data.dof.focus_distance = c["dof"]
    data.clip_start, data.clip_end = c.get("clip", (0.1, 100.0))
    scene.render.use_border = scene.render.use_crop_to_border = c.get("border", False)
    if c.get("border"):
        scene.render.border_min_x, scene.render.border_max_y = 0.25, 0.8
    cam = bpy.data.objects.new("Cam", data)
    scene.collection.objects.link(cam)
    cam.location = (7.5, -6.0, 4.5)
    target = Vector((0.4, 0.2, 1.6))
    q = (target - cam.location).to_track_quat('-Z', 'Y')
    cam.rotation_euler = (q @ Euler((0, 0, math.radians(c.get("roll", 0)))).to_quaternion()).to_euler()
    cam.scale = c.get("scale", (1, 1, 1))
    if "parent" in c:
        rig = bpy.data.objects.new("Rig", None)
        scene.collection.objects.link(rig)
        rig.location, rig.rotation_euler, rig.scale = c["parent"]["loc"], c["parent"]["rot"], c["parent"]["scale"]
        cam.parent = rig
        if "move" in c["parent"]:
            rig.keyframe_insert("location", frame=1)
            rig.location = rig.location + Vector(c["parent"]["move"])
            rig.keyframe_insert("location", frame=4)
    if "move" in c:
        cam.keyframe_insert("location", frame=1)
        cam.location = cam.location + Vector(c["move"])
        cam.keyframe_insert("location", frame=4)
    if "turn" in c:
        cam.keyframe_insert("rotation_euler", frame=1)
        cam.rotation_euler.z += math.radians(c["turn"])
        cam.keyframe_insert("rotation_euler", frame=4)
    scene.camera = cam
    if c.get("empty"):
        rig = bpy.data.objects.new("Rig", None)
        scene.collection.objects.link(rig)
        scene.camera = rig
    scene.frame_set(c.get("proj", 1))
    bpy.context.view_layer.update()
    w = scene.render.resolution_x * scene.render.resolution_percentage // 100
    h = scene.render.resolution_y * scene.render.resolution_percentage // 100
    with open(os.path.join(out, name + ".proj"), "w") as f:
        for x in (-1.5, 0.4, 2.0):
            for y in (-1.0, 0.2, 1.5):
                for z in (0.0, 1.6, 3.0):
                    p = Vector((x, y, z))
                    v = world_to_camera_view(scene, cam, p)
                    if data.type == "PERSP" and not c.get("empty") and v.z > 0:
                        f.write("%.9g %.9g %.9g %.6f %.6f\n" % (x, z, -y, v.x * w, (1.0 - v.y) * h))
    scene.frame_set(c.get("save", 1))
    bpy.ops.wm.save_as_mainfile(filepath=os.path.join(out, name + ".blend"))


out_dir = sys.argv[sys.argv.index("--") + 1]
os.makedirs(out_dir, exist_ok=True)
for n, cfg in CASES.items():
    build(n, cfg, out_dir)
print("blender_cameras: %d scenes in %s" % (len(CASES), out_dir))
