"""Multi-start in parallel: solve a scenario's guesses in separate processes, one per core.

A scenario's guesses are independent solves of the same NLP (the reference's "best optimal cost
among guesses"; docs/formulation.md, "Cases"). With ``solver.guess_workers = W > 1`` :func:`solve_guesses` runs up to W of
them at once, each in a fresh process (``spawn``) that rebuilds the problem from the scenario
(a second or so) and returns its :class:`~predgait.solve.ipopt.SolveResult` through a pipe. The
CasADi/IPOPT solve itself is single-process, so on a 2-core machine two guesses take about the
time of the slower one instead of the sum.

Signals: the workers run in their own process groups, so a terminal's Ctrl-C reaches only the
parent, which forwards one SIGTERM to each running worker; each worker then stops IPOPT after
its current iteration and sends back its partial result (status ``User_Requested_Stop``), and
no further guess is started. A second signal aborts. SIGUSR1 is forwarded as it is (each
worker's L-BFGS phase ends and continues with the exact Hessian, see
:func:`predgait.solve.ipopt.solve_nlp`).

Inside a daemonic process (a Dask worker of ``predgait study``, which already runs one scenario
per core) the guesses are solved one after the other instead.
"""
from __future__ import annotations

import multiprocessing as mp
import os
import signal
import sys
from multiprocessing.connection import wait

from ..errors import SolverError
from ..solve.signals import handlers

__all__ = ["solve_guesses", "parallel_allowed"]


def parallel_allowed() -> bool:
    """False inside a daemonic process (which may not start children)."""
    return not mp.current_process().daemon


def _worker(scenario, index: int, progress: bool, out_dir, conn) -> None:
    """Child process: build the scenario's problem, solve guess ``index``, send the outcome."""
    os.setpgrp()   # the parent forwards signals (a terminal's SIGINT reaches the parent only)
    try:
        from .prepare import prepare
        from .solving import coarse_runs, solve_guess

        run = prepare(scenario)
        coarse = coarse_runs(scenario, run)
        label, res, stages = solve_guess(run, coarse, index, progress, out_dir)
        conn.send(("ok", label, res, stages))
    except BaseException as e:   # noqa: BLE001 - reported to the parent, which raises it
        import traceback

        conn.send(("error", type(e).__name__, str(e), traceback.format_exc()))
    finally:
        conn.close()


class _Forward:
    """While waiting for the workers: the first SIGINT/SIGTERM is forwarded as SIGTERM to each
    running worker (a graceful stop); a second one aborts with KeyboardInterrupt."""

    def __init__(self, procs: dict):
        self.procs = procs
        self.requested = False

    def _handler(self, signum, frame):
        if self.requested:
            self._send(signal.SIGKILL)
            raise KeyboardInterrupt
        self.requested = True
        sys.stderr.write(f"\nsignal {signum}: stopping every guess after its current iteration (again to abort)\n")
        self._send(signal.SIGTERM)

    def _send(self, sig):
        for p in self.procs.values():
            if p.is_alive():
                try:
                    os.kill(p.pid, sig)
                except ProcessLookupError:
                    pass

    def _forward_switch(self, signum, frame):   # SIGUSR1: every guess switches to the exact Hessian
        self._send(signal.SIGUSR1)

    def __enter__(self):
        self._block = handlers({signal.SIGINT: self._handler, signal.SIGTERM: self._handler,
                                signal.SIGUSR1: self._forward_switch})
        self._block.__enter__()
        return self

    def __exit__(self, *exc):
        self._block.__exit__(*exc)
        return False


def solve_guesses(scenario, n_guesses: int, workers: int, progress: bool, out_dir=None) -> list[tuple[str, object, list]]:
    """Solve guesses ``0 .. n_guesses-1`` of ``scenario`` in up to ``workers`` processes at once.

    Returns (label, SolveResult, mesh-continuation stages) per solved guess, in guess order.
    After an interruption the guesses not yet started are left out. A worker that fails with an
    exception re-raises it here as SolverError naming the guess (with the worker's traceback);
    a worker that dies without an answer (killed, out of memory) raises SolverError too.
    """
    ctx = mp.get_context("spawn")
    pending = list(range(n_guesses))
    procs: dict[int, object] = {}
    conns: dict[object, int] = {}
    done: dict[int, tuple] = {}
    with _Forward(procs) as fwd:
        while pending or procs:
            while pending and len(procs) < workers and not fwd.requested:
                i = pending.pop(0)
                recv, send = ctx.Pipe(duplex=False)
                p = ctx.Process(target=_worker, args=(scenario, i, bool(progress), out_dir, send), name=f"guess-{i}")
                p.start()
                send.close()
                procs[i], conns[recv] = p, i
            if fwd.requested:
                pending.clear()
            if not procs:
                break
            for conn in wait(list(conns)):
                i = conns.pop(conn)
                try:
                    msg = conn.recv()
                except EOFError:
                    msg = ("error", "WorkerDied", f"exit code {procs[i].exitcode}", "")
                conn.close()
                procs.pop(i).join()
                if msg[0] == "error":
                    fwd._send(signal.SIGTERM)
                    raise SolverError("worker_failed", f"guess {i} failed in its worker process: "
                                                       f"{msg[1]}: {msg[2]}\n{msg[3]}")
                done[i] = msg[1:]
                if getattr(msg[2], "interrupted", False):
                    pending.clear()
    return [done[i] for i in sorted(done)]
