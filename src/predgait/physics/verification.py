"""Verification of the CasADi skeleton against OpenSim (inverse dynamics over random states).

The model is read with :func:`~predgait.osim.edit.opensim4_rounding` applied, so it is exactly
what OpenSim 4 simulates (OpenSim rounds OpenSim-3 inertias and joint frames to 6 digits on
load). For models with coordinate couplers (the child's patellae), OpenSim gets the full
coordinate state with consistent dependent coordinates, and its full-coordinate generalized
forces are projected onto the independent coordinates: τ_ind = Jᵀ τ_full, J = ∂q_full/∂q_ind.
More generally OpenSim gets its own speeds U (Euler-angle rates, except the angular velocity
of Ball/Free joints, see ``Skeleton.opensim_speeds``) and J = ∂U/∂q̇_ind. The skeleton uses
``bias="simbody"`` (OpenSim's CustomJoint bias acceleration; the same as the exact one unless
a CustomJoint's rotations share a coordinate, as in the walker knee).

OpenSim is reached only through :mod:`predgait.bridge` (a subprocess).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from ..osim.edit import opensim4_rounding
from ..osim.reader import read_osim
from .skeleton import Skeleton

__all__ = ["RandomStates", "random_states", "inverse_dynamics_error"]

#: Random-state ranges: translations are clipped to [-1, 1.5] m; speeds and accelerations
#: are uniform in ±(1 m/s, 3 m/s²) for translations and ±(3 rad/s, 10 rad/s²) for rotations.
TRANSLATION_RANGE_M = (-1.0, 1.5)
TRANSLATION_VA = (1.0, 3.0)
ROTATION_VA = (3.0, 10.0)


@dataclass
class RandomStates:
    """Random states of a model's independent coordinates and their full-coordinate images.

    ``q, qd, qdd``: S × n (independent coordinates, rad or m, /s, /s²); ``Q, QD, QDD``: S × n_full
    (every coordinate, dependent ones consistent); ``J``: S × n_full × n (∂q_full/∂q_ind).
    """

    path: Path
    skeleton: Skeleton
    full_names: tuple[str, ...]
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    Q: np.ndarray
    QD: np.ndarray
    QDD: np.ndarray
    J: np.ndarray


def random_states(path, n_states: int = 60, seed: int = 0, bias: str = "simbody") -> RandomStates:
    """``n_states`` states uniform within the coordinates' ranges (translations clipped, see
    module constants), with their full-coordinate images for OpenSim. ``bias`` of the
    skeleton (see :class:`~predgait.physics.skeleton.Skeleton`)."""
    path = Path(path)
    model = opensim4_rounding(read_osim(path))
    sk = Skeleton(model, bias=bias)
    names, qfull = sk.full_coordinates()
    _, u_full = sk.opensim_full_speeds()
    J = ca.jacobian(u_full, sk.qd)
    udot_full = ca.jtimes(u_full, sk.q, sk.qd) + ca.jtimes(u_full, sk.qd, sk.qdd)
    full = ca.Function("full", [sk.q, sk.qd, sk.qdd], [qfull, u_full, udot_full, J])
    rng = np.random.default_rng(seed)
    q, qd, qdd = (np.empty((n_states, sk.n)) for _ in range(3))
    for i, c in enumerate(sk.coordinate_names):
        coord = model.coordinates[c]
        lo, hi = coord.range
        if coord.motion_type == "translational":
            lo, hi = max(lo, TRANSLATION_RANGE_M[0]), min(hi, TRANSLATION_RANGE_M[1])
            vmax, amax = TRANSLATION_VA
        else:
            vmax, amax = ROTATION_VA
        q[:, i] = rng.uniform(lo, hi, n_states)
        qd[:, i] = rng.uniform(-vmax, vmax, n_states)
        qdd[:, i] = rng.uniform(-amax, amax, n_states)
    outs = [full(q[s], qd[s], qdd[s]) for s in range(n_states)]
    Q, QD, QDD = (np.array([np.array(o[k]).ravel() for o in outs]) for k in range(3))
    Jn = np.array([np.array(o[3]) for o in outs])
    return RandomStates(path, sk, tuple(names), q, qd, qdd, Q, QD, QDD, Jn)


def inverse_dynamics_error(path, n_states: int = 60, seed: int = 0, states: RandomStates | None = None) -> dict:
    """Max |τ − τ_OpenSim| over random states (N·m for rotations, N for translations).

    Returns ``id_max_abs_error``, ``id_worst_state``, ``id_worst_coordinate``,
    ``id_tau_max_abs`` (largest |τ_OpenSim|, to show the comparison is not between zeros),
    ``id_n_states``, ``id_seed``, ``id_bias``. Needs OpenSim through the bridge (raises BridgeError otherwise).
    """
    from .. import bridge

    st = states or random_states(path, n_states, seed)
    out = bridge.call("inverse_dynamics", model=st.path, coordinates=list(st.full_names),
                      q=st.Q, qd=st.QD, qdd=st.QDD)
    tau_os = np.einsum("sf,sfi->si", np.asarray(out["tau"]), st.J)
    fid = st.skeleton.id_function()
    tau = np.array([np.array(fid(st.q[s], st.qd[s], st.qdd[s])).ravel() for s in range(st.q.shape[0])])
    err = np.abs(tau - tau_os)
    s, i = np.unravel_index(int(np.argmax(err)), err.shape)
    return {"id_max_abs_error": float(err.max()), "id_worst_state": int(s),
            "id_worst_coordinate": st.skeleton.coordinate_names[i], "id_tau_max_abs": float(np.abs(tau_os).max()),
            "id_n_states": int(st.q.shape[0]), "id_seed": int(seed), "id_bias": st.skeleton.bias}
