"""Named solver profiles: bundles of ``[solver]`` settings (docs/solver-profiles.md).

A profile is a list of scenario overrides (``predgait simulate --set`` texts) applied before
the caller's own: ``predgait simulate CONFIG --profile fast`` and a study's ``profile = "fast"``.
It names settings, nothing else, so a scenario run with a profile has the same effective values
(and the same study fingerprint) as one that spells them out.

* ``reference``: the reference formulation's IPOPT set-up: L-BFGS throughout, IPOPT's own
  barrier update and linear solve with the limited-memory Hessian, no restarts, no exact-Hessian
  phase.
* ``reference_extended``: ``reference`` with the L-BFGS update's columns inside the factorized
  matrix (IPOPT's ``limited_memory_aug_solver = "extended"``): the same steps in exact arithmetic,
  cheaper linear algebra.
* ``fast``: the same L-BFGS start, with the barrier update chosen at every iteration from the
  complementarity (never-monotone mode, LOQO oracle), the L-BFGS update inside the factorized
  matrix, a restart every 100 L-BFGS iterations (a fresh analysis of the KKT matrix by MUMPS),
  and a switch to the exact Hessian when L-BFGS creeps (1.5 % over 50 iterations with the
  constraint violation below 0.02) or after 900 iterations.

Every decision a profile makes depends on iteration counts and on the numbers IPOPT reports,
never on measured time, so the same scenario takes the same path on any machine and load.
"""
from __future__ import annotations

from ..errors import ConfigError

__all__ = ["PROFILES", "profile_overrides"]

_PHASE_FIELDS = ("lbfgs_restart_every", "exact_hessian_after", "exact_hessian_on_stall", "lbfgs_mu_globalization", "lbfgs_mu_oracle", "lbfgs_aug_solver")
_SPEC = ('solver.hessian_approximation="limited-memory"', 'solver.mu_strategy="adaptive"', "solver.tol=1e-4",
         "solver.max_iter=20000")

PROFILES: dict[str, tuple[str, ...]] = {
    "reference": _SPEC + tuple(f"solver.{f}=none" for f in _PHASE_FIELDS),
    "reference_extended": _SPEC + tuple(f"solver.{f}=none" for f in _PHASE_FIELDS if f != "lbfgs_aug_solver")
    + ('solver.lbfgs_aug_solver="extended"',),
    "fast": _SPEC + ("solver.lbfgs_restart_every=100",
                     "solver.exact_hessian_after=900", "solver.exact_hessian_on_stall=0.015",
                     "solver.stall_infeasibility=0.02", 'solver.lbfgs_mu_globalization="never-monotone-mode"',
                     'solver.lbfgs_mu_oracle="loqo"', 'solver.lbfgs_aug_solver="extended"'),
}


def profile_overrides(name, where: str = "profile", file=None) -> tuple[str, ...]:
    """The overrides of profile ``name``; ConfigError naming ``where`` for an unknown one."""
    if name not in PROFILES:
        raise ConfigError(where, f"unknown solver profile {name!r} (profiles: {', '.join(PROFILES)})", file)
    return PROFILES[name]
