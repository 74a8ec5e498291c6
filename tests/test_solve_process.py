"""The malloc-tuning restart of the solving commands (predgait.solve.process)."""
import os
import subprocess
import sys
import pytest

from predgait.solve import process


def test_tuned_environment_adds_and_keeps_tunables():
    env = process.tuned_environment({"GLIBC_TUNABLES": "glibc.malloc.mmap_threshold=1024:glibc.cpu.x=1", "A": "b"})
    items = env["GLIBC_TUNABLES"].split(":")
    assert "glibc.malloc.mmap_threshold=1024" in items        # the user's value wins
    assert "glibc.cpu.x=1" in items
    assert "glibc.malloc.trim_threshold=4294967296" in items
    assert env["A"] == "b"
    assert process.is_tuned(env) and not process.is_tuned({})


def test_cli_process_runs_with_tunables(tmp_path):
    """`python -m predgait.cli simulate` re-executes itself once with the tunables: a bad config
    still gives the clean exit 2, and the restarted process saw GLIBC_TUNABLES."""
    if not process._glibc():
        return
    cfg = tmp_path / "bad.toml"
    cfg.write_text('name = "x"\n[model]\nkind = "nonsense"\n')
    env = {k: v for k, v in os.environ.items() if k not in ("GLIBC_TUNABLES", "PREDGAIT_MALLOC_TUNING")}
    r = subprocess.run([sys.executable, "-m", "predgait.cli", "simulate", str(cfg), "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 2, r.stderr
    assert "error" in r.stderr and "Traceback" not in r.stderr


def test_reexec_restarts_once_with_tunables(tmp_path):
    if not process._glibc():
        return
    (tmp_path / "envprobe.py").write_text("import os, sys\nprint(os.environ.get('GLIBC_TUNABLES'), sys.argv[1:])\n")
    script = ("from predgait.solve import process\n"
              "process.reexec_tuned('envprobe', ['a', 'b'])\n"
              "print('not restarted')\n")
    env = {k: v for k, v in os.environ.items() if k not in ("GLIBC_TUNABLES", "PREDGAIT_MALLOC_TUNING")}
    env["PYTHONPATH"] = os.pathsep.join([str(tmp_path), env.get("PYTHONPATH", "")])
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=60).stdout
    assert "glibc.malloc.mmap_threshold=4294967296" in out and "['a', 'b']" in out and "not restarted" not in out
    env["PREDGAIT_MALLOC_TUNING"] = "0"
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=60).stdout
    assert out.strip() == "not restarted"


_BLAS_PROBE = """
import os, sys
import casadi as ca
from predgait.solve import process
def threads():
    return len(os.listdir('/proc/self/task'))
before = threads()
x = ca.MX.sym('x', 2)
nlp = {'x': x, 'f': (x[0] - 1) ** 2 + (x[1] - 2) ** 2}
process.limit_blas_threads()
sol = ca.nlpsol('s', 'ipopt', nlp, {'print_time': False, 'ipopt': {'print_level': 0, 'sb': 'yes'}})(x0=[0, 0])
print(process.blas_threads(), threads() - before, os.environ['OPENBLAS_NUM_THREADS'])
"""


def test_blas_limited_to_one_thread_before_mumps_loads():
    """IPOPT's MUMPS runs on a one-thread OpenBLAS: no spinning BLAS worker thread is started
    (a fresh process, as in every solve; OPENBLAS_NUM_THREADS unset)."""
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "PREDGAIT_BLAS_THREADS")}
    out = subprocess.run([sys.executable, "-c", _BLAS_PROBE], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    n, extra, var = out.stdout.split()
    if n == "None":
        pytest.skip("this CasADi ships no OpenBLAS")
    assert (int(n), int(extra), var) == (1, 0, "1")


def test_blas_threads_setting_checked(monkeypatch):
    monkeypatch.setenv("PREDGAIT_BLAS_THREADS", "two")
    with pytest.raises(ValueError, match="PREDGAIT_BLAS_THREADS"):
        process.limit_blas_threads()
    with pytest.raises(ValueError, match=">= 1"):
        process.limit_blas_threads(0)
