"""Process settings that make IPOPT's linear algebra faster: glibc's malloc thresholds and a
single-threaded BLAS under MUMPS.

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

The OpenBLAS that CasADi ships under MUMPS starts one worker thread per core. MUMPS's fronts
on these problems are too small for threaded BLAS to pay: with two threads the N = 150 child
solve ran no faster alone on the machine, and its worker thread spun in ``sched_yield``
(12 s of ``sys`` time in 15 iterations), taking the core from whatever else ran. Two
solves side by side (the multi-start main job) were 1.5x slower per iteration for it.
:func:`limit_blas_threads` sets OpenBLAS to one thread (``PREDGAIT_BLAS_THREADS`` to change).
"""
from __future__ import annotations

import ctypes
import functools
import os
import platform
import sys
from pathlib import Path

__all__ = ["MALLOC_TUNABLES", "tuned_environment", "is_tuned", "reexec_tuned", "limit_blas_threads",
           "blas_threads"]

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


_BLAS_ENV = "PREDGAIT_BLAS_THREADS"


@functools.lru_cache(maxsize=1)
def _openblas():
    """CasADi's bundled OpenBLAS (``libcasadi-tp-openblas``), loaded once, or None when absent."""
    import casadi

    for lib in sorted(Path(casadi.__file__).parent.glob("libcasadi-tp-openblas.so*")):
        try:
            blas = ctypes.CDLL(str(lib))
            blas.openblas_set_num_threads.argtypes = [ctypes.c_int]
            blas.openblas_get_num_threads.restype = ctypes.c_int
            return blas
        except (OSError, AttributeError):
            continue
    return None


def blas_threads() -> int | None:
    """Number of threads of CasADi's bundled OpenBLAS, or None when CasADi has none."""
    blas = _openblas()
    return None if blas is None else int(blas.openblas_get_num_threads())


def limit_blas_threads(n: int | None = None) -> int | None:
    """Set the thread count of the OpenBLAS that MUMPS uses to ``n`` (default
    ``$PREDGAIT_BLAS_THREADS``, else 1) for this process; returns the count now in force, or None
    when CasADi ships no OpenBLAS (nothing to do). ``PREDGAIT_BLAS_THREADS`` takes precedence over
    ``OPENBLAS_NUM_THREADS``; the latter is set too (unless already set) so that processes started
    from this one inherit the setting."""
    if n is None:
        text = os.environ.get(_BLAS_ENV, "1")
        try:
            n = int(text)
        except ValueError:
            raise ValueError(f"{_BLAS_ENV}={text!r}: expected a positive whole number of threads") from None
    if n < 1:
        raise ValueError(f"BLAS threads must be >= 1, got {n}")
    os.environ.setdefault("OPENBLAS_NUM_THREADS", str(n))
    blas = _openblas()
    if blas is None:
        return None
    blas.openblas_set_num_threads(int(n))
    return int(blas.openblas_get_num_threads())
