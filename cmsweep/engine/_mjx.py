"""Import MJX once, quietly: mujoco.mjx prints "Failed to import warp" to stdout when the optional
warp-lang package is absent, which would pollute the CLI's output."""

import contextlib
import io

with contextlib.redirect_stdout(io.StringIO()):
    from mujoco import mjx  # noqa: F401
    from mujoco.mjx._src import derivative, support  # noqa: F401
    from mujoco.mjx._src import forward as mjx_forward  # noqa: F401
