"""`python -m cmsweep render`: a video (GIF) of one instance, rendered offscreen by MuJoCo.

The run is the reference backend (MuJoCo C, float64), so what is shown is what the report measures; frames are
taken every `every` physics steps and labelled with the time and the run's orderliness class
(Table 2, computed on the whole run first). Offscreen rendering needs an OpenGL backend without a
display: OSMesa (Debian package libosmesa6; MUJOCO_GL=osmesa, the default here) or EGL with a GPU
driver (MUJOCO_GL=egl). MuJoCo reads MUJOCO_GL when first imported: `python -m cmsweep render`
sets it before that; a program that imports cmsweep must set it itself.
"""

import mujoco
import numpy as np
from PIL import Image, ImageDraw

from cmsweep.engine import simulate
from cmsweep.measures.order import classify


def _camera(mobile):
    cam = mujoco.MjvCamera()
    cam.lookat[:] = (0.0, 0.0, 0.12)
    cam.distance, cam.azimuth, cam.elevation = (2.2 if mobile else 1.1), 45.0, (-35.0 if mobile else -25.0)
    return cam


def render_run(body, setup, params, path, every=3, size=(320, 240)):
    """Write an animated GIF of one instance. Returns (order class, number of frames)."""
    from cmsweep.measures.table import is_mobile

    mobile = is_mobile(body)       # a walking robot: the camera follows it, the label gives its path
    cls, onset = classify(simulate(body, setup, params, "reference").xy, body.tc)
    label = f"class {cls}" + (f", order from {onset:.1f} s" if np.isfinite(onset) else "")
    renderer = mujoco.Renderer(body.mj_model, size[1], size[0])
    cam, frames, steps = _camera(mobile), [], [0]

    def take(data, k):        # k counts substeps within a chaos step; steps[0] counts them all
        steps[0] += 1
        if (steps[0] - 1) % every == 0:
            if mobile:
                x, y = body.global_xy(data)
                cam.lookat[:] = (*data.xipos[body.global_body_id, :2], 0.1)
                label_now = f"x {x:+.2f} m, y {y:+.2f} m"
            renderer.update_scene(data, cam)
            img = Image.fromarray(renderer.render())
            ImageDraw.Draw(img).text((6, 6), f"t = {data.time:5.2f} s   {label_now if mobile else label}",
                                     fill=(255, 255, 255))
            frames.append(img.quantize(colors=64))

    simulate(body, setup, params, "reference", on_substep=take)
    renderer.close()
    frames[0].save(path, save_all=True, append_images=frames[1:], loop=0,
                   duration=int(1000 * body.mj_model.opt.timestep * every))
    return cls, len(frames)
