"""The reader helper process: one JSON job per stdin line; each job runs in a forked child.

Started by :mod:`hhvalid.ingest.worker` as ``python -m hhvalid.ingest.server``. The helper imports the
readers once; every file is then decoded in a fresh ``fork()`` of it, so a segfault or a hang in a reader
kills only that child, and the reply says how it ended (exit code or signal, or timed out).
"""

from __future__ import annotations

import json
import os
import signal
import sys
import time
import traceback
from pathlib import Path
from typing import Any

from hhvalid.errors import HhvalidError
from hhvalid.paths import atomic_write_text


def _child(job: dict[str, Any], result_path: str) -> None:
    from hhvalid.ingest.decode import run_job  # late: preloaded by serve(), not by whoever imports this

    try:
        meta = run_job(job)
        res: dict[str, Any] = {"status": "ok", "meta": meta}
    except HhvalidError as exc:
        res = {"status": "error", "kind": type(exc).__name__, "message": exc.message, "file": exc.file,
               "field": exc.field, "hint": exc.hint}
    except Exception as exc:  # a reader bug or an unforeseen corruption: still one clear line
        res = {"status": "error", "kind": "IngestError", "message": f"{type(exc).__name__}: {str(exc)[:200]}",
               "file": job.get("path"), "field": job.get("field"), "hint": "the file is probably corrupt",
               "traceback": traceback.format_exc(limit=5)}
    atomic_write_text(Path(result_path), json.dumps(res))


def _fork_one(job: dict[str, Any], result_path: str, timeout_s: float) -> dict[str, Any]:
    pid = os.fork()
    if pid == 0:  # child: never return into the server loop
        code = 1
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 1)
            _child(job, result_path)
            code = 0
        finally:
            os._exit(code)
    deadline = time.monotonic() + timeout_s
    delay = 0.002
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return {"exitcode": os.waitstatus_to_exitcode(status), "timed_out": False}
        if time.monotonic() > deadline:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            return {"exitcode": -9, "timed_out": True}
        time.sleep(delay)
        delay = min(delay * 2, 0.05)


def serve() -> None:
    """The helper's loop: one JSON job per stdin line, one JSON reply per stdout line."""
    import asammdf  # noqa: F401  (preload the readers once; children inherit them)
    import can  # noqa: F401
    import cantools  # noqa: F401

    # load the compiled flag kernel once here, so no child pays numba's import and cache load
    import numpy as np
    import pyarrow.parquet  # noqa: F401

    import hhvalid.ingest.decode  # noqa: F401  # late: preloaded in the server process only
    import hhvalid.ingest.dewesoft  # noqa: F401  # late: preloaded in the server process only
    from hhvalid.ingest.kernels import channel_flags  # late: preloaded in the server process only

    channel_flags(np.arange(3.0), np.zeros(3, np.float32), -1.0, 1.0, 10.0, 0.1, 2, True)
    channel_flags(np.arange(3.0), np.zeros(3), -1.0, 1.0, 10.0, 0.1, 2, True)

    for line in sys.stdin:
        req = json.loads(line)
        reply = _fork_one(req["job"], req["result"], float(req["timeout"]))
        sys.stdout.write(json.dumps(reply) + "\n")
        sys.stdout.flush()


if __name__ == "__main__":
    serve()
