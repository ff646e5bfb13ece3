"""MAVProxy as its user runs it, for the tests that fly ppf with it: a real ``mavproxy.py``
process, typed at on stdin, its console lines gathered as they come (waits are on a line, never
on the clock)."""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest


class MavProxyConsole:
    """MAVProxy as its user runs it, typed at on stdin; its output lines gathered by a thread."""

    def __init__(self, master: str, cwd: Path, modules: str = "signing,wp,cmdlong") -> None:
        mavproxy = shutil.which("mavproxy.py", path=str(Path(sys.executable).parent))
        if mavproxy is None:
            pytest.skip("MAVProxy is not installed (pip install '.[test]' installs it)")
        env = dict(os.environ, HOME=str(cwd))  # its ~/.mavproxy and logs stay in the test's directory
        command = [sys.executable, mavproxy, "--master", master, "--nowait"]
        if modules:
            command += ["--default-modules", modules]
        self.proc = subprocess.Popen(
            command, cwd=cwd, env=env, text=True,
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        )  # fmt: skip
        self.lines: list[str] = []
        self.changed = threading.Condition()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            with self.changed:
                self.lines.append(line.rstrip())
                self.changed.notify_all()

    def type(self, command: str) -> int:
        """Type ``command``; the number of lines before it (for :meth:`wait_line`)."""
        with self.changed:
            mark = len(self.lines)
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()
        return mark

    def wait_line(self, part: str, after: int = 0, timeout_s: float = 30.0) -> str:
        deadline = time.monotonic() + timeout_s
        with self.changed:
            while True:
                found = [line for line in self.lines[after:] if part in line]
                if found:
                    return found[0]
                left = deadline - time.monotonic()
                assert left > 0 and self.proc.poll() is None, (
                    f"MAVProxy never said {part!r}: {self.lines[-20:]}"
                )
                self.changed.wait(left)

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.type("exit")
        try:
            self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
