"""The one writer of every file the tool writes (figures, animations,
parameter and gain files, primitive libraries): whole or not at all."""

import os
import tempfile
from pathlib import Path

#: The process's umask, read once at import (os.umask can only read it by
#: setting it, which is not thread-safe).
_UMASK = os.umask(0o022)
os.umask(_UMASK)


def write_file(filename, content):
    """Writes ``content`` (str: UTF-8 text; bytes; or a function that
    writes into the binary file object it is given) to ``filename`` and
    returns its Path.  The directory is created; the content goes to a
    temporary file created exclusively in it (a unique name: a planted
    file or link is never followed) that is renamed over ``filename``
    (os.replace) once complete.  A failure (a full disk, ``ulimit -f``)
    removes the temporary file, leaves an old ``filename`` as it was and
    raises OSError naming the file."""
    path = Path(filename)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        handle, temporary = tempfile.mkstemp(dir=path.parent,
                                             prefix=f".{path.name}.",
                                             suffix=".partial")
    except OSError as e:
        raise _named(e, path) from e
    try:
        with os.fdopen(handle, "wb") as f:
            if callable(content):
                content(f)
            else:
                f.write(content.encode("utf-8") if isinstance(content, str)
                        else content)
        os.chmod(temporary, 0o666 & ~_UMASK)  # mkstemp's is 0o600
        os.replace(temporary, path)
    except BaseException as e:
        os.unlink(temporary)
        if isinstance(e, OSError):
            raise _named(e, path) from e
        raise
    return path


def _named(error, path):
    """error's OSError type, "cannot write PATH: reason", its errno."""
    named = type(error)(f"cannot write {path}: {error.strerror or error}")
    named.errno = error.errno
    return named
