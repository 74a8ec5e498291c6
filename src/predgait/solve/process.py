"""Process settings that make IPOPT's linear algebra faster: glibc's malloc thresholds.

MUMPS allocates and frees its large work arrays on every factorization. With glibc's default
thresholds each such array is a fresh ``mmap`` that the kernel must zero page by page and that
``free`` hands back at once, so a third to a half of the linear-algebra time goes to page
faults (the ``sys`` column of IPOPT's timing statistics). Raising the mmap and trim thresholds
keeps the arrays in the heap and reuses them: IPOPT + MUMPS took about 1.3–1.5× less wall
time per iteration on the CP child at N = 50 (``benchmarks/ipopt_split.py``, see
``benchmarks/README.md``).

glibc reads these settings only when a process starts, so :func:`reexec_tuned` restarts the
running command once with them (``GLIBC_TUNABLES``). Set ``PREDGAIT_MALLOC_TUNING=0`` to turn
it off. It is a no-op off glibc (macOS, Windows, musl).
"""
from __future__ import annotations

import os
import platform
import sys

__all__ = ["MALLOC_TUNABLES", "tuned_environment", "is_tuned", "reexec_tuned"]

#: glibc tunables: keep allocations up to 4 GiB in the heap and never trim it back.
MALLOC_TUNABLES = {"glibc.malloc.mmap_threshold": "4294967296", "glibc.malloc.trim_threshold": "4294967296"}
_OFF = "PREDGAIT_MALLOC_TUNING"


def _glibc() -> bool:
    return sys.platform.startswith("linux") and platform.libc_ver()[0] == "glibc"


def is_tuned(env: dict | None = None) -> bool:
    """True when ``env`` (default ``os.environ``) already carries :data:`MALLOC_TUNABLES`."""
    env = os.environ if env is None else env
    have = dict(item.split("=", 1) for item in env.get("GLIBC_TUNABLES", "").split(":") if "=" in item)
    return all(k in have for k in MALLOC_TUNABLES)


def tuned_environment(env: dict | None = None) -> dict:
    """A copy of ``env`` (default ``os.environ``) with :data:`MALLOC_TUNABLES` added to
    ``GLIBC_TUNABLES``; tunables already set there are kept as they are."""
    env = dict(os.environ if env is None else env)
    items = [i for i in env.get("GLIBC_TUNABLES", "").split(":") if i]
    have = {i.split("=", 1)[0] for i in items}
    items += [f"{k}={v}" for k, v in MALLOC_TUNABLES.items() if k not in have]
    env["GLIBC_TUNABLES"] = ":".join(items)
    return env


def reexec_tuned(module: str, argv: list[str]) -> None:
    """Replace this process by ``python -m module *argv`` with the tuned malloc settings, unless
    it already has them, is not on glibc, or ``PREDGAIT_MALLOC_TUNING=0``. Returns only when
    nothing was done (or the exec failed)."""
    if os.environ.get(_OFF, "1") == "0" or not _glibc() or is_tuned():
        return
    env = tuned_environment()
    env[_OFF] = "0"   # never loop, whatever glibc makes of the tunables
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        os.execve(sys.executable, [sys.executable, "-m", module, *argv], env)
    except OSError:
        return
