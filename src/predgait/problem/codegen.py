"""Compiled node functions: CasADi C code generation, compiled once and cached by content.

:func:`compiled` turns a CasADi Function (one mesh or collocation node) into the same function
evaluated by machine code: its C source (``CodeGenerator``) is hashed, compiled with the system C
compiler into ``<cache>/codegen/<name>_<sha>.so`` unless that file exists, and loaded with
``casadi.external``. The result can be mapped (serial or threads) like the original. A compiler
failure raises :class:`~predgait.errors.PredgaitError` with the compiler's message.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
from pathlib import Path

import casadi as ca

from ..errors import PredgaitError
from ..cache import cache_dir

__all__ = ["compiled", "CFLAGS"]

#: compiler flags (-O1: most of -O3's speed on this straight-line code at a fraction of the compile time)
CFLAGS = ("-O1", "-fPIC", "-shared")


def _compiler() -> str:
    cc = os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc") or shutil.which("clang")
    if not cc:
        raise PredgaitError("compiled node functions need a C compiler (gcc, cc or clang, or $CC); "
                            "none found: set solver.compiled = false")
    return cc


def compiled(fn: ca.Function, folder: Path | None = None) -> ca.Function:
    """``fn`` as a compiled external function (same name, inputs and outputs), with its first-order
    forward and reverse derivatives compiled too (for AD through it, e.g. the cost gradient)."""
    name = fn.name()
    cg = ca.CodeGenerator(f"{name}.c", {"with_header": False, "casadi_real": "double"})
    cg.add(fn)
    cg.add(fn.forward(1))   # fwd1_<name>, adj1_<name>: what casadi.external differentiates with
    cg.add(fn.reverse(1))
    src = cg.dump()
    digest = hashlib.sha256((src + " ".join(CFLAGS)).encode("utf-8")).hexdigest()[:20]
    folder = Path(folder) if folder is not None else cache_dir() / "codegen"
    folder.mkdir(parents=True, exist_ok=True)
    lib = folder / f"{name}_{digest}.so"
    if not lib.is_file():
        c_file = folder / f"{name}_{digest}.{os.getpid()}.c"
        tmp = folder / f"{name}_{digest}.{os.getpid()}.so"
        c_file.write_text(src, encoding="utf-8")
        r = subprocess.run([_compiler(), *CFLAGS, "-o", str(tmp), str(c_file), "-lm"], capture_output=True, text=True)
        c_file.unlink(missing_ok=True)
        if r.returncode != 0:
            tmp.unlink(missing_ok=True)
            raise PredgaitError(f"compiling node function {name} failed: {r.stderr.strip()[-2000:]}")
        os.replace(tmp, lib)
    return ca.external(name, str(lib))
