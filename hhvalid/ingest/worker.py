"""Read untrusted files in a child process with a timeout; the child writes the decoded file to the cache.

asammdf and dwdatareader have crashed interpreters on corrupt files (segfaults, stack overflows), so every
raw file is decoded in a forked worker. The worker writes its result as Parquet + JSON into the cache
entry (samples never cross the process boundary); the parent only learns "ok" or the error, and a crash
or a timeout becomes a clean "corrupt file" :class:`IngestError`.
"""

from __future__ import annotations

import atexit
import json
import os
import signal
import subprocess
import sys
import threading
import time
import traceback
from pathlib import Path
from typing import Any

from hhvalid.errors import ChannelError, HhvalidError, IngestError
from hhvalid.paths import atomic_write_text

DEFAULT_TIMEOUT_S = 300.0


class _Server:
    """A helper interpreter with the readers imported, forking one child per file.

    It is ``multiprocessing``'s forkserver idea without re-importing the caller's ``__main__`` in every
    child (which breaks scripts and notebooks): the helper is ``python -m hhvalid.ingest.worker`` and
    speaks one JSON line per job on stdin/stdout.
    """

    def __init__(self) -> None:
        self.proc: subprocess.Popen[str] | None = None
        self.lock = threading.Lock()

    def _start(self) -> subprocess.Popen[str]:
        if self.proc is None or self.proc.poll() is not None:
            self.proc = subprocess.Popen([sys.executable, "-m", "hhvalid.ingest.worker"], stdin=subprocess.PIPE,
                                         stdout=subprocess.PIPE, text=True, bufsize=1)
            atexit.register(self.close)
        return self.proc

    def run(self, job: dict[str, Any], result_path: Path, timeout_s: float) -> dict[str, Any]:
        with self.lock:
            for _attempt in (0, 1):
                proc = self._start()
                assert proc.stdin is not None and proc.stdout is not None
                try:
                    proc.stdin.write(json.dumps({"job": job, "result": str(result_path), "timeout": timeout_s}) + "\n")
                    proc.stdin.flush()
                    line = proc.stdout.readline()
                except (BrokenPipeError, OSError):
                    line = ""
                if line:
                    reply: dict[str, Any] = json.loads(line)
                    return reply
                self.proc = None  # the helper itself died: start a new one once
            raise IngestError("the reader process could not be started", file=job.get("path"))

    def close(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            try:
                assert self.proc.stdin is not None
                self.proc.stdin.close()
                self.proc.wait(5)
            except Exception:
                self.proc.kill()
        self.proc = None


_SERVER = _Server()


def _child(job: dict[str, Any], result_path: str) -> None:
    from hhvalid.ingest.decode import run_job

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


def run_in_worker(job: dict[str, Any], result_path: Path, timeout_s: float = DEFAULT_TIMEOUT_S) -> dict[str, Any]:
    """Run ``job`` in a child process; return the child's metadata or raise a clean :class:`IngestError`."""
    result_path.parent.mkdir(parents=True, exist_ok=True)
    if result_path.exists():
        result_path.unlink()
    reply = _SERVER.run(job, result_path, timeout_s)
    where = {"file": job.get("path"), "field": job.get("field")}
    if reply.get("timed_out"):
        raise IngestError(f"reading took longer than {timeout_s:.0f} s and was stopped", **where,
                          hint="the file is probably corrupt; copy it again")
    if not result_path.exists():
        code = int(reply.get("exitcode", 1))
        sig = f"signal {signal.Signals(-code).name}" if code < 0 else f"exit code {code}"
        raise IngestError(f"the reader crashed ({sig}): the file is corrupt or truncated", **where,
                          hint="copy the log off the rig again")
    res = json.loads(result_path.read_text(encoding="utf-8"))
    os.unlink(result_path)
    if res["status"] != "ok":
        cls = ChannelError if res.get("kind") == "ChannelError" else IngestError
        raise cls(res["message"], file=res.get("file"), field=res.get("field"), hint=res.get("hint"))
    meta: dict[str, Any] = res["meta"]
    return meta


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
    import pyarrow.parquet  # noqa: F401

    import hhvalid.ingest.decode  # noqa: F401

    for line in sys.stdin:
        req = json.loads(line)
        reply = _fork_one(req["job"], req["result"], float(req["timeout"]))
        sys.stdout.write(json.dumps(reply) + "\n")
        sys.stdout.flush()


if __name__ == "__main__":
    serve()
