import os
import sys

# Offscreen rendering: MuJoCo picks its OpenGL platform when it is first imported, so the choice
# is made here, before anything imports mujoco (OSMesa unless the user chose, e.g. MUJOCO_GL=egl).
if len(sys.argv) > 1 and sys.argv[1] == "render":
    os.environ.setdefault("MUJOCO_GL", "osmesa")
    os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

from cmsweep.cli import main  # noqa: E402

sys.exit(main())
