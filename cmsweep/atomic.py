"""Files written whole or not at all: a temp file beside the target, renamed onto it. The bottom
layer, so that every layer that writes a file (the engine's record of the fastest backend, the
pipeline's results) writes it one way."""

import json
import os
import pathlib
import tempfile


def _read_umask():
    # os.umask can only be read by setting it: done once, at import, before any thread writes
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


FILE_MODE = 0o666 & ~_read_umask()      # what open() gives a new file under the user's umask


def write_atomic(path, write):
    """Call write(tmp) on a temp file of its own beside path, then rename it to path: a reader
    sees the whole file or none, and processes writing the same path at once (a Ray task and its
    retry on another node) cannot move each other's temp file away. The file gets the mode a
    plain open() would give it (0666 less the user's umask: 0644 by default), not the temp file's
    private 0600, so collaborators on a shared filesystem can read the results."""
    path = pathlib.Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_json(path, obj, **dump_args):
    write_atomic(path, lambda tmp: pathlib.Path(tmp).write_text(json.dumps(obj, **dump_args)))
