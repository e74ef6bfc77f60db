"""The Blender add-on end to end, inside Blender (ctest label studio):

    blender -b --factory-startup --python-exit-code 1 --python tests/blender/test_addon.py -- OUT

Installs hbake_blender.zip (client/blender/build_zip.py) and enables it, starts hbaked on
loopback, bakes the bundled example through the add-on's Submit operator with the sun-lamp scene
preset, and checks: the job's spec carries the sun's range; the maps load as Non-Color images
whose pixels equal the fetched EXRs (read back by oiiotool, not by Blender); Cancel cancels a
queued job; and a Cycles (CPU) render of a plane with the add-on's node group under the sun at
30 degrees matches `hbaked render` (hbake's own METHOD 5 shading of the same light) within the
stated tolerance. Figures go to OUT/blender_test.json. Environment: HBAKED, HBAKE_EXAMPLES.
"""
import importlib.util
import json
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import bpy
import numpy as np
from mathutils import Vector

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "client" / "python" / "tests"))
from daemon import EXAMPLES, Daemon  # noqa: E402

# build_zip by path: client/blender itself must not be on sys.path, or `hbake_blender` would
# import from the source folder instead of the installed zip.
_spec = importlib.util.spec_from_file_location("build_zip",
                                               REPO / "client" / "blender" / "build_zip.py")
build_zip = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(build_zip)

HBAKED = os.environ.get("HBAKED", str(REPO / "build" / "release" / "server" / "hbaked"))
MAX_ABS, MAX_RMS = 1e-3, 1e-4  # Cycles render vs hbaked render, per pixel (linear shading)
ELEVATION, AZIMUTH = 30.0, 135.0


def read_image(path: Path) -> np.ndarray:
    """An image as float32 rows top to bottom, channels last, read by oiiotool (OpenImageIO, not
    Blender): its --dumpdata text, one line per pixel in row-major order."""
    text = subprocess.run(["oiiotool", "--dumpdata", str(path)], check=True, capture_output=True,
                          text=True).stdout.splitlines()
    head = text[0].split(":", 1)[1].split(",")
    w, h = (int(v) for v in head[0].split("x"))
    c = int(head[1].split()[0])
    values = [line.split(":", 1)[1].split() for line in text[1:] if line.strip().startswith("Pixel")]
    a = np.array(values, dtype=np.float32)
    return a.reshape(h, w, c)


def blender_pixels(image) -> np.ndarray:
    """A loaded image's float pixels, rows top to bottom, RGBA."""
    w, h = image.size
    a = np.empty(w * h * 4, dtype=np.float32)
    image.pixels.foreach_get(a)
    return a.reshape(h, w, 4)[::-1]


def check(cond, what):
    if not cond:
        raise AssertionError(what)
    print(f"ok: {what}")


def main():
    out = Path(sys.argv[sys.argv.index("--") + 1]).resolve()
    shutil.rmtree(out, ignore_errors=True)  # nothing from an earlier run
    out.mkdir(parents=True)
    figures = {}

    # Install and enable the add-on from its zip, as a user would.
    zip_path = build_zip.build(out / "hbake_blender.zip")
    bpy.ops.preferences.addon_install(filepath=str(zip_path), overwrite=True)
    bpy.ops.preferences.addon_enable(module="hbake_blender")
    import hbake_blender
    check(hasattr(bpy.types.Scene, "hbake"), "the add-on registered its settings")

    data = out / "daemon"
    data.mkdir(exist_ok=True)
    daemon = Daemon(data).start()
    queued_only = None
    try:
        prefs = bpy.context.preferences.addons["hbake_blender"].preferences
        prefs.server = daemon.url

        # The scene: a 2x2 plane (UVs along +x, +y), a sun at 30 degrees, azimuth 135.
        for o in list(bpy.data.objects):
            bpy.data.objects.remove(o)
        bpy.ops.mesh.primitive_plane_add(size=2.0, location=(0, 0, 0))
        plane = bpy.context.active_object
        material = bpy.data.materials.new("hbake test")
        plane.data.materials.append(material)
        sun_data = bpy.data.lights.new("Sun", "SUN")
        sun = bpy.data.objects.new("Sun", sun_data)
        bpy.context.scene.collection.objects.link(sun)
        e, a = math.radians(ELEVATION), math.radians(AZIMUTH)
        toward = Vector((math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)))
        sun.rotation_mode = "QUATERNION"
        sun.rotation_quaternion = toward.to_track_quat("Z", "Y")
        bpy.context.view_layer.update()

        s = bpy.context.scene.hbake
        s.source = "IMAGE"
        s.image = bpy.data.images.load(str(EXAMPLES / "rocks.png"))
        rocks = json.loads((EXAMPLES / "rocks.json").read_text())
        s.shadowed_normal, s.normal, s.ao, s.bent_normal = True, True, True, False
        s.depth = rocks["depth"]
        s.quality = "production"
        s.preset = "SUN"
        s.sun = sun
        s.spread = math.radians(20)
        s.material = material
        s.out_dir = str(out / "maps")

        t0 = time.monotonic()
        result = bpy.ops.hbake.submit()
        figures["bake_seconds"] = time.monotonic() - t0
        check(result == {"FINISHED"} and s.state == "succeeded",
              f"Submit baked the example ({s.state}: {s.message})")
        check(s.fraction == 1.0 and s.job_id, "the panel's progress reached 100 %")

        # The job as the daemon has it: the scene from the sun lamp's direction.
        import hbake_blender.hbake as client_pkg
        job = client_pkg.Client(daemon.url).job(s.job_id)
        light = job.data["spec"]["scene"]["lights"][0]
        check(abs(light["elevation"][0] - 10) < 0.01 and abs(light["elevation"][1] - 50) < 0.01,
              f"the scene's elevation range is the sun's 30 +- 20 degrees: {light['elevation']}")
        # The cone of 20 degrees about the sun spans asin(sin 20 / cos 30) = 23.26 degrees of
        # azimuth either side at the sun's elevation.
        half = math.degrees(math.asin(math.sin(math.radians(20)) / math.cos(math.radians(30))))
        check(abs(light["azimuth"][0] - (135 - half)) < 0.01
              and abs(light["azimuth"][1] - (135 + half)) < 0.01,
              f"the scene's azimuth range is the sun's 135 +- {half:.2f} degrees: "
              f"{light['azimuth']}")

        # Loaded images = the fetched EXRs (oiiotool's reading), Non-Color.
        task = hbake_blender.TASK["current"]
        check(sorted(Path(i.filepath).name for i in task.files)
              == sorted(o["file"] for o in job.outputs), "every map of the job was loaded")
        worst = 0.0
        for image in task.files:
            check(image.colorspace_settings.name == "Non-Color", f"{image.name} is Non-Color")
            ref = read_image(Path(image.filepath))
            got = blender_pixels(image)[:, :, :ref.shape[2]]
            check(got.shape == ref.shape, f"{image.name}: {got.shape} pixels as the file")
            worst = max(worst, float(np.abs(got - ref).max()))
        figures["loaded_vs_file_max_abs"] = worst
        check(worst <= 1e-6, f"loaded pixels equal the files' (max |diff| {worst:.2g})")

        # Cycles: the plane seen from above, orthographic, one pixel per texel, emission only.
        scene = bpy.context.scene
        w, h = task.files[0].size
        cam_data = bpy.data.cameras.new("Camera")
        cam_data.type = "ORTHO"
        cam_data.ortho_scale = 2.0
        cam = bpy.data.objects.new("Camera", cam_data)
        cam.location = (0, 0, 5)
        scene.collection.objects.link(cam)
        scene.camera = cam
        scene.render.engine = "CYCLES"
        scene.cycles.device = "CPU"
        scene.cycles.samples = 4
        scene.cycles.use_denoising = False
        scene.cycles.filter_width = 0.01
        scene.cycles.max_bounces = 0
        scene.render.resolution_x, scene.render.resolution_y = w, h
        scene.render.resolution_percentage = 100
        scene.render.film_transparent = False
        scene.view_settings.view_transform = "Standard"
        scene.view_settings.look = "None"
        scene.view_settings.exposure = 0.0
        scene.view_settings.gamma = 1.0
        if scene.world is None:
            scene.world = bpy.data.worlds.new("World")
        scene.world.use_nodes = False
        scene.world.color = (0, 0, 0)
        scene.render.image_settings.file_format = "OPEN_EXR"
        scene.render.image_settings.color_depth = "32"
        scene.render.image_settings.color_mode = "RGB"
        render_path = out / "cycles.exr"
        scene.render.filepath = str(render_path)
        scene.frame_set(scene.frame_current)  # evaluates the drivers from the sun lamp
        combine = material.node_tree.nodes["hbake light direction"]
        driven = [combine.inputs[i].default_value for i in range(3)]
        check(max(abs(d - t) for d, t in zip(driven, toward)) < 1e-5,
              f"the node group's light direction follows the sun lamp: {driven}")
        t0 = time.monotonic()
        bpy.ops.render.render(write_still=True)
        figures["cycles_seconds"] = time.monotonic() - t0

        ref_path = out / "hbaked_render.exr"
        subprocess.run([HBAKED, "render", str(out / "maps"), "--light",
                        f"{ELEVATION},{AZIMUTH}", "--out", str(ref_path)], check=True)
        cycles = read_image(render_path)[:, :, 0]
        ref = read_image(ref_path)[:, :, 0]
        check(cycles.shape == ref.shape, f"render sizes {cycles.shape}")
        diff = cycles.astype(np.float64) - ref
        figures.update(render_max_abs=float(np.abs(diff).max()),
                       render_rms=float(np.sqrt(np.mean(diff ** 2))),
                       render_mean=float(ref.mean()), render_size=[w, h],
                       light_elevation=ELEVATION, light_azimuth=AZIMUTH)
        check(figures["render_mean"] > 0.1, f"the render is lit (mean {figures['render_mean']:.3f})")
        check(figures["render_max_abs"] <= MAX_ABS and figures["render_rms"] <= MAX_RMS,
              f"Cycles vs hbaked render: max |diff| {figures['render_max_abs']:.2g} <= {MAX_ABS}, "
              f"RMS {figures['render_rms']:.2g} <= {MAX_RMS}")

        # A second bake replaces the nodes the first added, and a sun at the zenith's cone
        # takes every azimuth.
        count = len([x for x in material.node_tree.nodes if x.name.startswith("hbake ")])
        sun.rotation_quaternion = Vector((0.1, 0.0, 1.0)).normalized().to_track_quat("Z", "Y")
        bpy.context.view_layer.update()
        check(bpy.ops.hbake.submit() == {"FINISHED"} and s.state == "succeeded", "a second bake")
        again = len([x for x in material.node_tree.nodes if x.name.startswith("hbake ")])
        check(again == count, f"the second bake replaced the material's hbake nodes ({again})")
        light2 = client_pkg.Client(daemon.url).job(s.job_id).data["spec"]["scene"]["lights"][0]
        check(light2.get("azimuth", [0, 360]) == [0, 360] and light2["elevation"][1] == 90,
              f"a sun within the spread of the zenith: every azimuth ({light2})")

        # Cancel: a daemon without devices keeps the job queued until the cancel lands.
        qdata = out / "queued"
        qdata.mkdir(exist_ok=True)
        queued_only = Daemon(qdata, "--devices", "none").start()
        task = hbake_blender.Task(client_pkg.Client(queued_only.url), str(EXAMPLES / "rocks.png"),
                                  {"outputs": ["ao"]}, out / "never")
        hbake_blender.TASK["current"] = task
        task.start()
        deadline = time.monotonic() + 30
        while task.job is None and time.monotonic() < deadline:
            time.sleep(0.05)
        check(task.job is not None, "the queued job was submitted")
        bpy.ops.hbake.cancel()
        while not task.poll(bpy.context) and time.monotonic() < deadline:
            time.sleep(0.1)
        check(s.state == "canceled", f"Cancel canceled the job ({s.state}: {s.message})")
    finally:
        daemon.stop()
        if queued_only:
            queued_only.stop()
    (out / "blender_test.json").write_text(json.dumps(figures, indent=1))
    print("blender test figures:", json.dumps(figures))


main()
