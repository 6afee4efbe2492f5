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
from pathlib import Path
from typing import Any

from hhvalid.errors import ChannelError, IngestError

DEFAULT_TIMEOUT_S = 300.0


class _Server:
    """A helper interpreter with the readers imported, forking one child per file.

    It is ``multiprocessing``'s forkserver idea without re-importing the caller's ``__main__`` in every
    child (which breaks scripts and notebooks): the helper is ``python -m hhvalid.ingest.worker`` and
    speaks one JSON line per job on stdin/stdout (hhvalid.ingest.server).
    """

    def __init__(self) -> None:
        self.proc: subprocess.Popen[str] | None = None
        self.lock = threading.Lock()

    def _start(self) -> subprocess.Popen[str]:
        if self.proc is None or self.proc.poll() is not None:
            self.proc = subprocess.Popen([sys.executable, "-m", "hhvalid.ingest.server"], stdin=subprocess.PIPE,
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
