# tests/blender_dof.py: the depth-of-field check of tests/e2e_blender.sh. Builds a scene whose one
# particle sits at the centre of a small emitting sphere, out of focus (f/0.5 focused at 2 m, the
# sphere at 10 m), saves it as OUT.blend and renders it with Cycles to OUT.exr (a box filter
# 0.01 px wide, no denoising, a black world): the sphere's blob is Blender's own blur of that
# particle, a uniform disk (no aperture blades) convolved with the sphere's disk, whose radius
# in pixels by Blender's own world_to_camera_view goes to OUT.txt.
# usage: blender -b --factory-startup --python-exit-code 1 --python tests/blender_dof.py -- OUT
import sys

import bpy
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

out = sys.argv[sys.argv.index("--") + 1]
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.resolution_x, scene.render.resolution_y = 160, 120
scene.frame_start, scene.frame_end = 1, 1
spot = Vector((0.5, 0.3, 1.2))
mesh = bpy.data.meshes.new("emitter")
mesh.from_pydata([tuple(spot)], [], [])
emitter = bpy.data.objects.new("Emitter", mesh)
scene.collection.objects.link(emitter)
emitter.modifiers.new("smoke", 'PARTICLE_SYSTEM')
ps = emitter.particle_systems[0].settings
ps.count, ps.frame_start, ps.frame_end, ps.lifetime = 1, 1, 1, 100
ps.emit_from, ps.normal_factor, ps.render_type = 'VERT', 0.0, 'NONE'
ps.effector_weights.gravity = 0.0
RADIUS = 0.05
bpy.ops.mesh.primitive_uv_sphere_add(radius=RADIUS, location=spot, segments=64, ring_count=32)
glow = bpy.data.materials.new("glow")
glow.use_nodes = True
nodes = glow.node_tree.nodes
nodes.remove(nodes["Principled BSDF"])
em = nodes.new("ShaderNodeEmission")
em.inputs["Strength"].default_value = 1000.0
glow.node_tree.links.new(em.outputs[0], nodes["Material Output"].inputs[0])
bpy.context.object.data.materials.append(glow)
data = bpy.data.cameras.new("Cam")
data.lens = 50.0
data.dof.use_dof = True
data.dof.aperture_fstop, data.dof.focus_distance = 0.5, 2.0
cam = bpy.data.objects.new("Cam", data)
scene.collection.objects.link(cam)
cam.location = (7.5, -6.0, 4.5)
cam.rotation_euler = (Vector((0.4, 0.2, 1.6)) - cam.location).to_track_quat('-Z', 'Y').to_euler()
scene.camera = cam
scene.world = bpy.data.worlds.new("black")
scene.world.color = (0, 0, 0)
scene.render.engine = 'CYCLES'
scene.cycles.device = 'CPU'
scene.cycles.samples = 512
scene.cycles.use_denoising = False
scene.cycles.use_adaptive_sampling = False
scene.cycles.pixel_filter_type = 'BOX'
scene.cycles.filter_width = 0.01
scene.render.threads_mode, scene.render.threads = 'FIXED', 2
scene.render.image_settings.file_format = 'OPEN_EXR'
scene.render.image_settings.color_depth = '32'
scene.render.filepath = out + ".exr"
bpy.context.view_layer.update()
# The sphere's silhouette radius: the offset, by R, of its centre across the view.
c, e = (world_to_camera_view(scene, cam, p) for p in (spot, spot + RADIUS * cam.matrix_world.to_3x3().col[1]))
with open(out + ".txt", "w") as f:
    f.write("%.6f\n" % (abs(e.y - c.y) * scene.render.resolution_y))
bpy.ops.wm.save_as_mainfile(filepath=out + ".blend")
bpy.ops.render.render(write_still=True)
