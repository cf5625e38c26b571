# tests/blender_scene.py: builds the test scene of tests/e2e_blender.sh in Blender and saves it:
# an emitter with a particle system of a few particles, and an oblique, rolled perspective
# camera whose sensor fit is not the default (VERTICAL, a sensor height of its own) at a
# non-square resolution. Then, at frame F (stepped to from frame 1), writes each alive
# particle's id and Blender's own projection of it (bpy_extras' world_to_camera_view) in pixels,
# x right and y down from the image's top-left corner, as CSV rows id,px,py.
# usage: blender -b --factory-startup --python tests/blender_scene.py -- OUT.blend PROJ.csv F
import math
import sys

import bpy
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Euler, Vector

out_blend, out_proj, frame = sys.argv[sys.argv.index("--") + 1:][:3]
frame = int(frame)

for o in list(bpy.data.objects):
    bpy.data.objects.remove(o, do_unlink=True)
scene = bpy.context.scene
scene.render.resolution_x, scene.render.resolution_y = 200, 120
scene.render.resolution_percentage = 100
scene.render.fps = 24
scene.frame_start, scene.frame_end = 1, 8

mesh = bpy.data.meshes.new("emitter")
mesh.from_pydata([(-2.5, -2.5, 0), (2.5, -2.5, 0), (2.5, 2.5, 0), (-2.5, 2.5, 0)], [], [(0, 1, 2, 3)])
emitter = bpy.data.objects.new("Emitter", mesh)
scene.collection.objects.link(emitter)
emitter.location = (0.5, 0.3, 1.0)
emitter.rotation_euler = Euler((0.3, 0.2, 0.4))
emitter.modifiers.new("smoke", 'PARTICLE_SYSTEM')
ps = emitter.particle_systems[0].settings
ps.count = 8
ps.frame_start, ps.frame_end = 1, 1
ps.lifetime = 500
ps.emit_from = 'FACE'
ps.normal_factor = 3.0
ps.factor_random = 2.0
ps.effector_weights.gravity = 0.3
emitter.particle_systems[0].seed = 7

cam_data = bpy.data.cameras.new("Cam")
cam_data.type = 'PERSP'
cam_data.lens = 42.0
cam_data.sensor_fit = 'VERTICAL'
cam_data.sensor_height = 17.0
cam_data.sensor_width = 30.0        # ignored by VERTICAL: a mistake here would show
cam = bpy.data.objects.new("Cam", cam_data)
scene.collection.objects.link(cam)
cam.location = (7.5, -6.0, 4.5)
target = Vector((0.4, 0.2, 1.6))
q = (target - cam.location).to_track_quat('-Z', 'Y')
cam.rotation_euler = (q @ Euler((0, 0, math.radians(12))).to_quaternion()).to_euler()
scene.camera = cam

for f in range(1, frame + 1):
    scene.frame_set(f)
bpy.ops.wm.save_as_mainfile(filepath=out_blend)
depsgraph = bpy.context.evaluated_depsgraph_get()
psys = emitter.evaluated_get(depsgraph).particle_systems[0]
with open(out_proj, "w") as f:
    f.write("id,px,py\n")
    for i, p in enumerate(psys.particles):
        if p.alive_state != 'ALIVE':
            continue
        v = world_to_camera_view(scene, cam, p.location)
        f.write("%d,%.6f,%.6f\n" % (i, v.x * scene.render.resolution_x,
                                     (1.0 - v.y) * scene.render.resolution_y))
