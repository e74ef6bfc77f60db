"""hbake for Blender: bake a height map through an hbake daemon from the Image or Shader editor.

Preferences: the server URL and token. The panel (sidebar, "hbake" tab, in the Image and the
Shader editor): the height image (an image datablock or a file), the maps, depth, borders,
quality and a scene preset (the sun lamp's direction with a spread, METHOD 9). Submit uploads in
a background thread; a modal timer shows state, stage, progress and ETA in the panel and the
status bar; Cancel cancels the job on the server. The maps load as Non-Color images and, on
request, a material gets a node group that decodes the shadowed normal map with the sun's
direction, max(0, L.c), driven by the sun lamp, beside a classic normal-map setup.

The HTTP client is the `hbake` Python package (client/python), shipped inside this add-on's zip
(client/blender/build_zip.py); no Blender data is touched from the worker thread.
"""
import math
import queue
import tempfile
import threading
from pathlib import Path

import bpy
from bpy.props import (BoolProperty, EnumProperty, FloatProperty, PointerProperty,
                       StringProperty)

from . import hbake

bl_info = {
    "name": "hbake",
    "author": "hbake",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "Image Editor / Shader Editor > Sidebar > hbake",
    "description": "Bake shadowed normal maps, ao and bent normals through an hbake daemon",
    "category": "Material",
}

MAPS = (("shadowed_normal", "Shadowed normal"), ("normal", "Normal"), ("ao", "Ambient occlusion"),
        ("bent_normal", "Bent normal"))
NODE_GROUP = "hbake Shadowed Normal"


def prefs(context):
    return context.preferences.addons[__package__].preferences


class HBAKE_Preferences(bpy.types.AddonPreferences):
    bl_idname = __package__
    server: StringProperty(name="Server", default="http://127.0.0.1:8080",
                           description="URL of the hbake daemon (hbaked serve)")
    token: StringProperty(name="Token", subtype="PASSWORD", default="",
                          description="Bearer token of a daemon run with --auth token")

    def draw(self, context):
        self.layout.prop(self, "server")
        self.layout.prop(self, "token")


class HBAKE_Settings(bpy.types.PropertyGroup):
    source: EnumProperty(name="Height", items=(("IMAGE", "Image", "an image datablock"),
                                               ("FILE", "File", "a file on disk")))
    image: PointerProperty(name="Image", type=bpy.types.Image)
    filepath: StringProperty(name="File", subtype="FILE_PATH")
    out_dir: StringProperty(name="Output", subtype="DIR_PATH", default="//hbake",
                            description="folder for the maps (// is the .blend's folder)")
    shadowed_normal: BoolProperty(name="Shadowed normal", default=True)
    normal: BoolProperty(name="Normal", default=True)
    ao: BoolProperty(name="Ambient occlusion", default=True)
    bent_normal: BoolProperty(name="Bent normal", default=False)
    depth: FloatProperty(name="Depth", default=0.05, min=0.0001, max=10.0, precision=4,
                         description="height 1.0 = depth x the texture's width")
    borders: EnumProperty(name="Borders", items=(("wrap", "Wrap", "tileable"),
                                                 ("clamp", "Clamp", "edges extend")))
    quality: EnumProperty(name="Quality", default="production",
                          items=(("draft", "Draft", ""), ("production", "Production", ""),
                                 ("reference", "Reference", "")))
    preset: EnumProperty(name="Scene", items=(
        ("NONE", "Whole hemisphere", "light from anywhere above the surface"),
        ("SUN", "Sun lamp range", "the sun lamp's direction, plus or minus the spread")))
    sun: PointerProperty(name="Sun", type=bpy.types.Object,
                         poll=lambda self, o: o.type == "LIGHT" and o.data.type == "SUN")
    spread: FloatProperty(name="Spread", default=math.radians(20), min=0.0,
                          max=math.radians(90), subtype="ANGLE")
    material: PointerProperty(name="Material", type=bpy.types.Material,
                              description="add the decoding node group to this material")
    # What the running job shows (written by the modal timer only).
    job_id: StringProperty(name="Job")
    state: StringProperty(name="State")
    stage: StringProperty(name="Stage")
    fraction: FloatProperty(name="Progress", min=0.0, max=1.0, subtype="FACTOR")
    eta: FloatProperty(name="ETA", default=-1.0)
    message: StringProperty(name="Message")


def sun_direction(sun) -> tuple:
    """The direction toward the sun lamp (its local +Z in world space), the tangent frame of a
    plane lying in XY with its UVs along +x and +y."""
    z = sun.matrix_world.to_3x3().col[2].normalized()
    return (z.x, z.y, z.z)


def scene_of(settings) -> dict:
    """METHOD 9's scene for the preset: every direction within the spread of the sun lamp's,
    bounded by an elevation range (clipped to 0-90 degrees) and an azimuth range of half-width
    asin(sin s / cos e) (the cone's extent in azimuth at the sun's elevation e), or every
    azimuth when the cone reaches the zenith. Raises ValueError for a sun below the horizon by
    more than the spread."""
    if settings.preset != "SUN":
        return {}
    if settings.sun is None:
        raise ValueError("the Sun lamp range preset needs a sun lamp")
    x, y, z = sun_direction(settings.sun)
    elevation = math.degrees(math.asin(max(-1.0, min(1.0, z))))
    s = math.degrees(settings.spread)
    lo, hi = max(0.0, elevation - s), min(90.0, elevation + s)
    if hi <= 0.0:
        raise ValueError(f"the sun lamp is {-elevation:.1f} degrees below the horizon")
    light = {"type": "directional", "elevation": [round(lo, 3), round(hi, 3)]}
    if elevation + s < 90.0:
        azimuth = math.degrees(math.atan2(y, x)) % 360.0
        ratio = math.sin(math.radians(s)) / max(1e-9, math.cos(math.radians(elevation)))
        half = 180.0 if ratio >= 1.0 else math.degrees(math.asin(ratio))
        if half < 180.0:
            light["azimuth"] = [round((azimuth - half) % 360.0, 3),
                                round((azimuth + half) % 360.0, 3)]
    return {"lights": [light]}


def spec_of(settings) -> dict:
    outputs = [name for name, _ in MAPS if getattr(settings, name)]
    spec = {"outputs": outputs, "depth": settings.depth, "borders": settings.borders,
            "quality": settings.quality}
    scene = scene_of(settings)
    if scene:
        spec["scene"] = scene
    return spec


def height_input(settings):
    """The height map as a path or bytes, or raises ValueError saying what is missing."""
    if settings.source == "FILE":
        path = Path(bpy.path.abspath(settings.filepath))
        if not settings.filepath or not path.is_file():
            raise ValueError("choose a height map file")
        return str(path)
    image = settings.image
    if image is None:
        raise ValueError("choose a height image")
    if image.packed_file is not None:
        return bytes(image.packed_file.data)
    path = Path(bpy.path.abspath(image.filepath_raw or image.filepath))
    if path.is_file():
        return str(path)
    raise ValueError(f"image '{image.name}' has no file: save or pack it first")


class Task:
    """One bake: a worker thread talks to the daemon and posts what happens on a queue; poll(),
    on Blender's main thread, applies it to the settings and the UI."""

    def __init__(self, client, height, spec, out_dir: Path):
        self.client, self.height, self.spec, self.out_dir = client, height, spec, out_dir
        self.events = queue.Queue()
        self.job = None
        self.files = []
        self.done = False
        self.cancel_requested = False
        self.thread = threading.Thread(target=self._run, daemon=True)

    def start(self):
        self.thread.start()

    def _run(self):
        try:
            job = self.client.submit(self.height, self.spec)
            self.job = job
            if self.cancel_requested:  # Cancel was pressed during the upload
                self._cancel(job)
            self.events.put(("progress", job.id, job.state, job.stage, job.fraction, None))
            job.wait(on_progress=lambda j: self.events.put(
                ("progress", j.id, j.state, j.stage, j.fraction, j.eta_seconds)))
            if job.state != "succeeded":
                err = job.error or {}
                self.events.put(("end", job.state, err.get("message") or job.state, []))
                return
            files = job.download(self.out_dir)
            self.events.put(("end", "succeeded", f"{len(files)} maps in {self.out_dir}", files))
        except hbake.HbakeError as e:
            self.events.put(("end", "error", str(e), []))
        except Exception as e:  # noqa: BLE001 - whatever breaks, the UI must hear of it
            self.events.put(("end", "error", f"{e.__class__.__name__}: {e}", []))

    def cancel(self):
        self.cancel_requested = True
        job = self.job
        if job is not None and not job.done:
            threading.Thread(target=self._cancel, args=(job,), daemon=True).start()

    def _cancel(self, job):
        try:
            job.cancel()
        except (hbake.HbakeError, TimeoutError):
            pass  # already finished, or still stopping: the worker reports how it ended

    def poll(self, context) -> bool:
        """Applies the queued events; True once the bake ended (maps loaded if it succeeded)."""
        settings = context.scene.hbake
        while True:
            try:
                event = self.events.get_nowait()
            except queue.Empty:
                break
            if event[0] == "progress":
                _, job_id, state, stage, fraction, eta = event
                settings.job_id, settings.state, settings.stage = job_id, state, stage
                settings.fraction = fraction
                settings.eta = -1.0 if eta is None else float(eta)
                text = f"hbake: {state} {stage} {fraction:.0%}"
                if eta is not None:
                    text += f", ETA {eta:.0f} s"
                set_status(context, text)
            else:
                _, state, message, files = event
                settings.state, settings.message = state, message
                try:
                    if state == "succeeded":
                        settings.fraction = 1.0
                        self.files = load_maps(files)
                        if settings.material is not None:
                            add_node_group(settings.material, settings.sun, self.files)
                except Exception as e:  # noqa: BLE001 - the task ends whatever happens
                    settings.state = "error"
                    settings.message = f"loading the maps: {e.__class__.__name__}: {e}"
                finally:
                    set_status(context, None)
                    self.done = True
        for area in (context.screen.areas if context.screen else []):
            area.tag_redraw()
        return self.done


TASK = {"current": None}


def set_status(context, text):
    workspace = getattr(context, "workspace", None)
    if workspace is not None and not bpy.app.background:
        workspace.status_text_set(text)


def load_maps(paths):
    """The fetched maps as Non-Color images (reloaded when already loaded)."""
    images = []
    for p in paths:
        image = next((i for i in bpy.data.images
                      if Path(bpy.path.abspath(i.filepath)) == Path(p)), None)
        if image is None:
            image = bpy.data.images.load(str(p), check_existing=False)
        else:
            image.reload()
        image.colorspace_settings.name = "Non-Color"
        images.append(image)
    return images


def node_group():
    """max(0, L.c): inputs the shadowed normal map's colour (c, signed, as the EXR stores it) and
    the light direction L in the tangent frame; output the shading."""
    group = bpy.data.node_groups.get(NODE_GROUP)
    if group is not None:
        return group
    group = bpy.data.node_groups.new(NODE_GROUP, "ShaderNodeTree")
    if hasattr(group, "interface"):  # Blender 4.0 and newer
        group.interface.new_socket("Shadowed Normal", in_out="INPUT", socket_type="NodeSocketColor")
        group.interface.new_socket("Light Direction", in_out="INPUT", socket_type="NodeSocketVector")
        group.interface.new_socket("Shading", in_out="OUTPUT", socket_type="NodeSocketFloat")
    else:
        group.inputs.new("NodeSocketColor", "Shadowed Normal")
        group.inputs.new("NodeSocketVector", "Light Direction")
        group.outputs.new("NodeSocketFloat", "Shading")
    n = group.nodes
    gin, gout = n.new("NodeGroupInput"), n.new("NodeGroupOutput")
    dot = n.new("ShaderNodeVectorMath")
    dot.operation = "DOT_PRODUCT"
    clamp = n.new("ShaderNodeMath")
    clamp.operation = "MAXIMUM"
    clamp.inputs[1].default_value = 0.0
    gin.location, dot.location, clamp.location, gout.location = (-400, 0), (-150, 0), (50, 0), (250, 0)
    group.links.new(gin.outputs["Shadowed Normal"], dot.inputs[0])
    group.links.new(gin.outputs["Light Direction"], dot.inputs[1])
    group.links.new(dot.outputs["Value"], clamp.inputs[0])
    group.links.new(clamp.outputs[0], gout.inputs["Shading"])
    return group


def add_node_group(material, sun, images):
    """Adds to `material`: the shadowed normal map through the node group, its light direction
    driven by the sun lamp (Combine XYZ with drivers on the sun's +Z axis), shading an emission
    ("hbake shadowed normal" output); and beside it the classic setup, normal map -> Normal Map
    node -> Diffuse BSDF. The material's output is switched to the shadowed normal path."""
    material.use_nodes = True
    tree = material.node_tree
    by_name = {Path(i.filepath).stem: i for i in images}
    c_image = by_name.get("shadowed_normal")
    if c_image is None:
        return
    n = tree.nodes
    # A bake again replaces what an earlier one added (its nodes are named "hbake ...").
    for old in [x for x in n if x.name.startswith("hbake ")]:
        n.remove(old)
    tex = n.new("ShaderNodeTexImage")
    tex.name = tex.label = "hbake shadowed_normal"
    tex.image = c_image
    tex.interpolation = "Closest"
    tex.location = (-700, 300)
    light = n.new("ShaderNodeCombineXYZ")
    light.name = light.label = "hbake light direction"
    light.location = (-700, 0)
    if sun is not None:
        for axis, socket in enumerate(light.inputs):
            fcurve = socket.driver_add("default_value")
            driver = fcurve.driver
            driver.type = "SCRIPTED"
            var = driver.variables.new()
            var.name = "v"
            var.type = "SINGLE_PROP"
            var.targets[0].id_type = "OBJECT"
            var.targets[0].id = sun
            # RNA paths index matrix_world column first: [2][axis] is the lamp's +Z axis.
            var.targets[0].data_path = f"matrix_world[2][{axis}]"
            driver.expression = "v"  # a simple expression: no Python auto-run needed
    group = n.new("ShaderNodeGroup")
    group.node_tree = node_group()
    group.name = group.label = NODE_GROUP
    group.location = (-400, 200)
    emission = n.new("ShaderNodeEmission")
    emission.name = emission.label = "hbake shadowed normal"
    emission.location = (-150, 200)
    tree.links.new(tex.outputs["Color"], group.inputs["Shadowed Normal"])
    tree.links.new(light.outputs["Vector"], group.inputs["Light Direction"])
    tree.links.new(group.outputs["Shading"], emission.inputs["Strength"])
    emission.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    out = next((x for x in n if x.type == "OUTPUT_MATERIAL"), None) or n.new("ShaderNodeOutputMaterial")
    out.location = (100, 200)
    tree.links.new(emission.outputs["Emission"], out.inputs["Surface"])
    # The classic normal map beside it (not connected to the output).
    if "normal" in by_name:
        ntex = n.new("ShaderNodeTexImage")
        ntex.name = ntex.label = "hbake normal"
        ntex.image = by_name["normal"]
        ntex.location = (-700, -300)
        nmap = n.new("ShaderNodeNormalMap")
        nmap.location = (-400, -300)
        diffuse = n.new("ShaderNodeBsdfDiffuse")
        diffuse.name = diffuse.label = "hbake classic normal map"
        diffuse.location = (-150, -300)
        # The normal map node expects 0.5 n + 0.5; the EXR stores n signed.
        remap = n.new("ShaderNodeVectorMath")
        remap.operation = "MULTIPLY_ADD"
        remap.inputs[1].default_value = (0.5, 0.5, 0.5)
        remap.inputs[2].default_value = (0.5, 0.5, 0.5)
        remap.location = (-550, -300)
        tree.links.new(ntex.outputs["Color"], remap.inputs[0])
        tree.links.new(remap.outputs["Vector"], nmap.inputs["Color"])
        tree.links.new(nmap.outputs["Normal"], diffuse.inputs["Normal"])


class HBAKE_OT_submit(bpy.types.Operator):
    """Submit the height map to the hbake daemon and load the maps when it is done"""
    bl_idname = "hbake.submit"
    bl_label = "Bake with hbake"

    _timer = None

    def execute(self, context):
        if TASK["current"] is not None and not TASK["current"].done:
            self.report({"ERROR"}, "a bake is already running")
            return {"CANCELLED"}
        settings = context.scene.hbake
        try:
            height = height_input(settings)
            spec = spec_of(settings)
            if not spec["outputs"]:
                raise ValueError("choose at least one map")
            p = prefs(context)
            client = hbake.Client(p.server, token=p.token or None)
        except (ValueError, hbake.HbakeError) as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        out_dir = Path(bpy.path.abspath(settings.out_dir or "//hbake"))
        if not out_dir.is_absolute() or str(out_dir).startswith("//"):
            out_dir = Path(tempfile.gettempdir()) / "hbake"
        settings.job_id, settings.state, settings.stage, settings.message = "", "submitting", "", ""
        settings.fraction, settings.eta = 0.0, -1.0
        task = Task(client, height, spec, out_dir)
        TASK["current"] = task
        task.start()
        if bpy.app.background:
            # No event loop without a window: follow the task here.
            import time
            while not task.poll(context):
                time.sleep(0.1)
            return {"FINISHED"} if settings.state == "succeeded" else {"CANCELLED"}
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.2, window=context.window)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        task = TASK["current"]
        if task is None or task.poll(context):
            context.window_manager.event_timer_remove(self._timer)
            state = context.scene.hbake.state
            self.report({"INFO"} if state == "succeeded" else {"WARNING"},
                        f"hbake: {state}: {context.scene.hbake.message}")
            return {"FINISHED"}
        return {"PASS_THROUGH"}


class HBAKE_OT_cancel(bpy.types.Operator):
    """Cancel the running hbake job on the server"""
    bl_idname = "hbake.cancel"
    bl_label = "Cancel"

    @classmethod
    def poll(cls, context):
        task = TASK["current"]
        return task is not None and not task.done

    def execute(self, context):
        TASK["current"].cancel()
        context.scene.hbake.message = "cancel sent"
        return {"FINISHED"}


class HBAKE_PanelBase:
    bl_region_type = "UI"
    bl_category = "hbake"
    bl_label = "hbake"

    def draw(self, context):
        s = context.scene.hbake
        layout = self.layout
        layout.prop(s, "source", expand=True)
        layout.prop(s, "image" if s.source == "IMAGE" else "filepath")
        col = layout.column(heading="Maps")
        for name, _ in MAPS:
            col.prop(s, name)
        layout.prop(s, "depth")
        layout.prop(s, "borders")
        layout.prop(s, "quality")
        layout.prop(s, "preset")
        if s.preset == "SUN":
            layout.prop(s, "sun")
            layout.prop(s, "spread")
        layout.prop(s, "out_dir")
        layout.prop(s, "material")
        running = TASK["current"] is not None and not TASK["current"].done
        row = layout.row()
        row.enabled = not running
        row.operator("hbake.submit")
        if running:
            layout.operator("hbake.cancel")
        if s.state:
            box = layout.box()
            box.label(text=f"{s.state} {s.stage}" + (f"  ({s.job_id})" if s.job_id else ""))
            if running:
                box.prop(s, "fraction", text="Progress", slider=True)
                if s.eta >= 0:
                    box.label(text=f"ETA {s.eta:.0f} s")
            if s.message:
                box.label(text=s.message)


class HBAKE_PT_image(HBAKE_PanelBase, bpy.types.Panel):
    bl_idname = "HBAKE_PT_image"
    bl_space_type = "IMAGE_EDITOR"


class HBAKE_PT_shader(HBAKE_PanelBase, bpy.types.Panel):
    bl_idname = "HBAKE_PT_shader"
    bl_space_type = "NODE_EDITOR"

    @classmethod
    def poll(cls, context):
        return getattr(context.space_data, "tree_type", "") == "ShaderNodeTree"


CLASSES = (HBAKE_Preferences, HBAKE_Settings, HBAKE_OT_submit, HBAKE_OT_cancel, HBAKE_PT_image,
           HBAKE_PT_shader)


def register():
    for c in CLASSES:
        bpy.utils.register_class(c)
    bpy.types.Scene.hbake = PointerProperty(type=HBAKE_Settings)


def unregister():
    del bpy.types.Scene.hbake
    for c in reversed(CLASSES):
        bpy.utils.unregister_class(c)
