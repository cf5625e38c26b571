# scripts/blender/stf_export.py: a Blender scene as a spacetime-farm job. Writes one particle
# cache file a frame (DIR/particles_%04d.csv or .ply: id,x,y,z,t, one time step each, alive
# particles only) for an object's particle system, and DIR/scene.ini with the active camera,
# the render resolution and the frame clock, so that `stf render DIR/scene.ini` renders what
# Blender's camera sees (gas.history then assembles each frame's spacetime from the files).
#
# usage: blender -b FILE.blend --python scripts/blender/stf_export.py -- --out DIR
#            [--object NAME] [--frames A-B] [--format csv|ply]
#   --object  the object whose first particle system is written (default: the first object, by
#             name, that has one)
#   --frames  the frame range (default: the scene's frame_start-frame_end)
#   --format  csv (default) or ply (binary little-endian)
# Blender is Z up and our scenes Y up: every point (x, y, z) is written as (x, z, -y), a
# rotation, so the camera's handedness is kept. Frame f is at t = start_time + (f - 1) / fps
# seconds, fps = render.fps / render.fps_base, start_time = 0 (or what makes the first frame's
# time 0 when it is below 1). What would put the smoke at other pixels than Blender's is
# refused: the camera must be a perspective one with square pixels, no lens shift, no mirroring
# or shear in its transform (stf's pinhole has none of those), no cropped render border, and it
# must hold still over the frames written (stf's camera is one for the whole job): it is read
# at each of them. What Blender renders otherwise at the same pixels is a warning on stderr:
# depth of field (stf renders sharp) and a clip range that hides exported particles (stf's
# camera does not clip). Our own props (ground, teepee, sphere) are switched off; the light and
# the sky stay stf's defaults.
# exit codes: 0 written (with any warnings); 1 a scene that cannot be exported or an output that
# cannot be written (message on stderr, also for any other failure: Blender itself would exit 0
# after a Python error); 2 a bad command line.
import argparse
import math
import os
import struct
import sys

import bpy


def fail(msg, code=1):
    sys.stderr.write("stf_export: error: %s\n" % msg)
    sys.stderr.flush()
    sys.exit(code)


def parse_args():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    p = argparse.ArgumentParser(prog="stf_export.py", description="Writes a Blender particle "
                                "system as stf cache files and a scene.ini.")
    p.add_argument("--out", required=True, help="output folder (made if missing)")
    p.add_argument("--object", help="object with the particle system")
    p.add_argument("--frames", help="frame range A-B or one frame N")
    p.add_argument("--format", choices=("csv", "ply"), default="csv")
    try:
        return p.parse_args(argv)
    except SystemExit as e:
        sys.exit(2 if e.code else 0)


def frame_range(text, scene):
    if not text:
        return scene.frame_start, scene.frame_end
    try:
        a, _, b = text.partition("-")
        a, b = int(a), int(b) if b else int(a)
    except ValueError:
        fail("--frames %s: expected A-B or N" % text, 2)
    if a < 0 or b < a:
        fail("--frames %s: expected 0 <= A <= B" % text, 2)
    return a, b


def find_object(name):
    if name:
        obj = bpy.data.objects.get(name)
        if obj is None:
            fail("--object %s: no such object" % name)
        if not obj.particle_systems:
            fail("--object %s: it has no particle system" % name)
        return obj
    for obj in sorted(bpy.context.scene.objects, key=lambda o: o.name):
        if obj.particle_systems:
            return obj
    fail("no object in the scene has a particle system (give --object NAME)")


def y_up(v):
    """Blender's Z-up point or direction in our Y-up frame: a rotation about x."""
    return (v[0], v[2], -v[1])


def vec(v):
    return "%.9g, %.9g, %.9g" % tuple(v)


def camera_keys(scene, width, height):
    """The active camera as stf's (name, position, look_at, up, fov), Y up, at the current frame."""
    cam = scene.camera
    if cam is None:
        fail("the scene has no active camera")
    if cam.type != 'CAMERA':
        fail("the active camera %s is not a camera but an object of type %s" % (cam.name, cam.type))
    cam = cam.evaluated_get(bpy.context.evaluated_depsgraph_get())
    c = cam.data
    if c.type != 'PERSP':
        fail("camera %s is %s: only perspective cameras are supported" % (cam.name, c.type))
    if c.shift_x != 0 or c.shift_y != 0:
        fail("camera %s has a lens shift (%g, %g): stf's pinhole has none" % (cam.name, c.shift_x, c.shift_y))
    if scene.render.use_border and scene.render.use_crop_to_border:
        fail("the render border is cropped (Crop to Render Region): Blender's image is a part of "
             "the %dx%d frame that stf renders whole; turn Crop off (then Blender's frame is full "
             "size) or the border off" % (width, height))
    if scene.render.pixel_aspect_x != scene.render.pixel_aspect_y:
        fail("the render's pixels are not square (pixel aspect %g:%g)" %
             (scene.render.pixel_aspect_x, scene.render.pixel_aspect_y))
    # The sensor dimension that spans the fitted image side: AUTO fits sensor_width to the
    # larger side, HORIZONTAL sensor_width to the width, VERTICAL sensor_height to the height.
    fit = c.sensor_fit
    if fit == 'AUTO':
        fit, size = ('HORIZONTAL' if width >= height else 'VERTICAL'), c.sensor_width
    else:
        size = c.sensor_width if fit == 'HORIZONTAL' else c.sensor_height
    tan_half = size / 2.0 / c.lens
    if fit == 'HORIZONTAL':
        tan_half *= height / width          # stf's fov is the vertical one
    fov = math.degrees(2.0 * math.atan(tan_half))
    if not 1 <= fov <= 179:
        fail("camera %s: vertical field of view %g degrees, outside stf's 1..179" % (cam.name, fov))
    m = cam.matrix_world
    rot = m.to_3x3().normalized()
    # Blender renders through the normalized matrix as it is: a negative scale mirrors the
    # image, and a parent's non-uniform scale under a rotation shears it; a pinhole does neither.
    if rot.determinant() <= 0:
        fail("camera %s has a zero or negative scale (a mirrored image): stf's camera cannot "
             "mirror" % cam.name)
    shear = max(abs(rot.col[i].dot(rot.col[j])) for i, j in ((0, 1), (0, 2), (1, 2)))
    if shear > 1e-5:
        fail("camera %s's transform is sheared (axes %.3g degrees off square, from a parent's "
             "non-uniform scale): stf's camera cannot shear" % (cam.name, math.degrees(math.asin(min(1.0, shear)))))
    pos = m.translation
    view = -rot.col[2]                  # a camera looks down its local -Z, its up is local +Y
    up = rot.col[1]
    # What stf's camera cannot be but which moves no point off its pixel, for LookChecks'
    # warnings: the view frame in Blender's axes, the vertical half-angle's tangent and the
    # aspect, the clip range, and the depth of field (aperture radius, f-stop and focal
    # distance, as Cycles takes them).
    look = dict(pos=pos.copy(), right=rot.col[0].copy(), up=up.copy(), view=view.copy(),
                tan_v=math.tan(math.radians(fov) / 2.0), aspect=width / height,
                clip=(c.clip_start, c.clip_end), dof=None)
    if c.dof.use_dof:
        focus = c.dof.focus_distance
        if c.dof.focus_object is not None:
            focus = abs(view.dot(c.dof.focus_object.matrix_world.translation - pos))
        look["dof"] = (c.lens * 1e-3 / (2.0 * max(c.dof.aperture_fstop, 1e-5)),
                       c.dof.aperture_fstop, focus)
    return cam.name, y_up(pos), y_up(pos + view), y_up(up), fov, look


def camera_change(a, b):
    """How camera_keys result b differs from a ("position A, then B", the view direction, the up
    or the fov), or None if they are one camera up to float noise."""
    scale = 1.0 + max(abs(x) for v in a[1:4] for x in v)
    view = [[q - p for p, q in zip(k[1], k[2])] for k in (a, b)]
    for what, u, v in (("position", a[1], b[1]), ("view direction", view[0], view[1]),
                       ("up", a[3], b[3])):
        if any(abs(x - y) > 1e-6 * scale for x, y in zip(u, v)):
            return "%s %s, then %s" % (what, vec(u), vec(v))
    if abs(a[4] - b[4]) > 1e-6 * a[4]:
        return "fov %.6g, then %.6g degrees" % (a[4], b[4])
    return None


class LookChecks:
    """What Blender renders of the exported particles that stf's pinhole does not: particles in
    the view that the camera's clip range hides, and the depth of field's blur. Both are
    warnings, not refusals: every particle stays at Blender's pixel, unlike the refused cameras.
    Depths are along the view axis (Blender clips and focuses on planes); particles are their
    centres."""

    def __init__(self):
        self.seen = 0           # particle positions in the view (in front, inside the image)
        self.near = 0           # ... of them nearer than clip_start
        self.far = 0            # ... farther than clip_end
        self.clip = None        # the clip range of a frame that hid some
        self.dof = None         # (largest blur diameter in pixels, fstop, focal distance)

    def frame(self, look, points, height):
        """Adds one frame's Blender-axes particle positions seen through look."""
        near, far = look["clip"]
        tv, th = look["tan_v"], look["tan_v"] * look["aspect"]
        if look["dof"] and self.dof is None:
            self.dof = (0.0,) + look["dof"][1:]
        for p in points:
            d = p - look["pos"]
            z = d.dot(look["view"])
            if z <= 0 or abs(d.dot(look["right"])) > th * z or abs(d.dot(look["up"])) > tv * z:
                continue
            self.seen += 1
            if z < near or z > far:
                self.near += z < near
                self.far += z > far
                self.clip = look["clip"]
            if look["dof"]:
                # Through a lens point r off the axis, a point at depth z lands r |z - s| / z
                # off its pinhole place on the focal plane at s (Cycles' thin lens), a blur
                # twice that across; that plane spans 2 s tan_v over the image's height.
                r, fstop, s = look["dof"]
                b = r * abs(z - s) / z * height / (s * tv) if s > 0 else math.inf
                if b >= self.dof[0]:
                    self.dof = (b, fstop, s)

    def warn(self, cam_name):
        if self.clip:
            warn("camera %s clips its view to depths %g..%g: %d of the %d particle positions in "
                 "its view lie outside (%d nearer, %d farther) and are hidden in Blender's render, "
                 "but stf's camera does not clip and renders them"
                 % (cam_name, self.clip[0], self.clip[1], self.near + self.far, self.seen,
                    self.near, self.far))
        if self.dof:
            warn("camera %s has depth of field (f/%g, focused at %g): Blender blurs the particles "
                 "by up to %.3g px, stf's pinhole renders them sharp at the same pixels"
                 % ((cam_name,) + self.dof[1:] + self.dof[:1]))


def warn(msg):
    sys.stderr.write("stf_export: warning: %s\n" % msg)
    sys.stderr.flush()


def write_csv(path, rows):
    with open(path, "w") as f:
        f.write("id,x,y,z,t\n")
        for r in rows:
            f.write("%d,%.9g,%.9g,%.9g,%.9g\n" % r)


def write_ply(path, rows):
    with open(path, "wb") as f:
        f.write(("ply\nformat binary_little_endian 1.0\ncomment stf_export.py, Y up, t in seconds\n"
                 "element vertex %d\nproperty uint id\nproperty float x\nproperty float y\n"
                 "property float z\nproperty float t\nend_header\n" % len(rows)).encode())
        for r in rows:
            f.write(struct.pack("<Iffff", *r))


def main():
    args = parse_args()
    scene = bpy.context.scene
    first, last = frame_range(args.frames, scene)
    obj = find_object(args.object)
    # Blender's own integer arithmetic for the rendered size (a float percentage would make
    # 1500 px at 29 % 434 px, one short of Blender's 435).
    pct = scene.render.resolution_percentage
    width = max(1, scene.render.resolution_x * pct // 100)
    height = max(1, scene.render.resolution_y * pct // 100)
    fps = scene.render.fps / scene.render.fps_base
    start_time = (1 - first) / fps if first < 1 else 0.0
    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    pattern = os.path.join(out, "particles_%04d." + args.format)
    # Particles are simulated frame after frame: step from the scene's start to the first
    # frame written, so that a range starting late still has the simulation's state.
    for f in range(min(scene.frame_start, first), first):
        scene.frame_set(f)
    times = []
    keys = None
    checks = LookChecks()
    for f in range(first, last + 1):
        scene.frame_set(f)
        # The camera at every frame written, not at the frame the .blend was saved at.
        k = camera_keys(scene, width, height)
        if keys is None:
            keys = k
        elif camera_change(keys, k):
            fail("camera %s moves or changes between frames %d and %d (%s): stf's camera is one "
                 "for the whole job, so export a range over which it holds still (no scene.ini "
                 "written)" % (k[0], first, f, camera_change(keys, k)))
        psys = obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).particle_systems[0]
        t = start_time + (f - 1) / fps
        alive = [(i, p.location.copy()) for i, p in enumerate(psys.particles) if p.alive_state == 'ALIVE']
        checks.frame(k[5], [p for _, p in alive], height)
        rows = [(i,) + y_up(p) + (t,) for i, p in alive]
        (write_ply if args.format == "ply" else write_csv)(pattern % f, rows)
        times.append((f, t, len(rows)))
    cam_name, pos, look, up, fov = keys[:5]
    blend = bpy.data.filepath or "(unsaved)"
    with open(os.path.join(out, "scene.ini"), "w") as ini:
        ini.write("; written by scripts/blender/stf_export.py from %s (Blender %s): camera %s,\n"
                  "; particles of %s's system %s; Blender's Z up is our Y up: (x, y, z) -> (x, z, -y)\n"
                  % (blend, bpy.app.version_string, cam_name, obj.name, obj.particle_systems[0].name))
        ini.write("[image]\nwidth = %d\nheight = %d\n" % (width, height))
        ini.write("[anim]\nfirst = %d\nlast = %d\nfps = %.17g\nstart_time = %.17g\n"
                  % (first, last, fps, start_time))
        ini.write("; frame f is at start_time + (f - 1) / fps seconds:\n")
        for f, t, n in times:
            ini.write(";   frame %d: t = %.9g s, %d particles\n" % (f, t, n))
        ini.write("[camera]\nposition = %s\nlook_at = %s\nup = %s\nfov = %.17g\n"
                  % (vec(pos), vec(look), vec(up), fov))
        ini.write("[gas]\nsource = files\nparticles = %s\n" % pattern)
        ini.write("[ground]\nenabled = 0\n[teepee]\nenabled = 0\n[sphere]\nenabled = 0\n")
    checks.warn(cam_name)
    print("stf_export: %d frames (%d-%d) of %s -> %s, camera %s (fov %.4g, %dx%d)"
          % (last - first + 1, first, last, obj.name, out, cam_name, fov, width, height))


try:
    main()
except OSError as e:
    fail("%s: %s" % (e.filename or "I/O", e.strerror or e))
except Exception as e:      # Blender would print the traceback and exit 0
    fail("%s: %s" % (type(e).__name__, e))
