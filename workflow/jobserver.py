"""A client of GNU Make's job server, so that a study that runs several DEM runs side by side
(numerics-dem, calibrate-melt, ...) inside ``make -j N campaign`` takes its extra cores from
Make's budget instead of adding to it.

Make passes its job server to a recipe line it treats as recursive (one marked ``+`` or
naming ``$(MAKE)``) as ``--jobserver-auth=R,W`` (two pipe descriptors, GNU Make 4.3) or
``--jobserver-auth=fifo:PATH`` (4.4) in MAKEFLAGS.  Each token read from it is one more job
slot; the process already holds one implicitly.  Tokens are taken without waiting (a study
runs fewer jobs at once rather than block) and always given back.
"""
from __future__ import annotations

import os
import re
import select


def _auth(makeflags: str) -> str | None:
    m = re.search(r"--jobserver-(?:auth|fds)=(\S+)", makeflags)
    return m.group(1) if m else None


class JobServer:
    """Make's job server as seen from this process.

    ``state`` is "none" (no make -j above us: the caller's own limit applies), "ok" (tokens
    can be taken) or "closed" (make -j is above us but did not pass its descriptors to this
    recipe line: only the implicit slot may be used)."""

    def __init__(self, makeflags: str | None = None):
        flags = os.environ.get("MAKEFLAGS", "") if makeflags is None else makeflags
        self.tokens: list[bytes] = []
        self.rfd = self.wfd = None
        auth = _auth(flags)
        if auth is None:
            self.state = "none"
            return
        try:
            if auth.startswith("fifo:"):
                self.rfd = os.open(auth[5:], os.O_RDONLY | os.O_NONBLOCK)
                self.wfd = os.open(auth[5:], os.O_WRONLY)
            else:
                r, w = (int(x) for x in auth.split(","))
                if r < 0 or w < 0:
                    raise OSError("negative descriptor")
                os.fstat(r)
                os.fstat(w)
                self.rfd, self.wfd = r, w
            self.state = "ok"
        except (OSError, ValueError):
            self.state = "closed"

    def try_acquire(self) -> bool:
        """One more slot if Make has one free now (never waits)."""
        if self.state != "ok":
            return False
        ready, _, _ = select.select([self.rfd], [], [], 0)
        if not ready:
            return False
        try:
            tok = os.read(self.rfd, 1)
        except (BlockingIOError, InterruptedError):
            return False          # another client took it first
        if not tok:
            return False
        self.tokens.append(tok)
        return True

    def release(self) -> None:
        """Give one taken slot back."""
        if self.tokens:
            os.write(self.wfd, self.tokens.pop())

    def release_all(self) -> None:
        while self.tokens:
            self.release()


def dry_run(makeflags: str | None = None) -> bool:
    """True under ``make -n``: the first word of MAKEFLAGS holds the single-letter flags."""
    flags = os.environ.get("MAKEFLAGS", "") if makeflags is None else makeflags
    first = flags.split(" ")[0] if flags and not flags.startswith(" ") else ""
    return "n" in first and not first.startswith("-")
