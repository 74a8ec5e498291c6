"""A solved (or partially solved) gait cycle as named, unit-tagged arrays.

:class:`GaitTrajectory` gathers what :meth:`TranscribedNLP.unpack` and
:meth:`TranscribedNLP.outputs` return, **time-major** on the N mesh points k = 0 … N−1
(t_k = k·h, h = tf/N). States also keep their end-point value (mesh point N) in
:attr:`Quantity.end`, which the cycle reconstruction needs for the forward translation.

:meth:`GaitTrajectory.to_xarray` gives an ``xarray.Dataset`` with dims ``time`` × ``coordinate``,
``time`` × ``muscle``, ``time`` × ``axis`` (x, y, z in ground, y up), ``time`` ×
``passive_coordinate``, …; every variable has a ``units`` attribute.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..data.names import is_translation
from .metrics import HEEL_STRIKE_THRESHOLD_N, CycleReconstruction, reconstruct_cycle

__all__ = ["Quantity", "GaitTrajectory", "read_netcdf", "UNITS"]

AXES = ("x", "y", "z")

#: Units per quantity name ("rad|m": rad for rotations, m for translations, per coordinate).
UNITS = {
    "q": "rad|m", "qd": "rad/s|m/s", "qdd": "rad/s^2|m/s^2", "tau": "N*m|N",
    "a": "1", "da": "1/s", "a_syn": "1", "da_syn": "1/s", "ft": "1", "dft": "1/s",
    "a_act": "1", "e_act": "1", "a_fb_force": "1", "a_fb_rate": "1",
    "grf_l": "N", "grf_r": "N", "grm_l": "N*m", "grm_r": "N*m",
    "a_ff": "1", "a_tot": "1", "tendon_force": "N", "metabolic_rate": "W", "hill_residual": "1",
    "lMT": "m", "vMT": "m/s", "lM_tilde": "1", "vM": "m/s", "Fpass": "N",
    "passive_torque": "N*m", "muscle_moment": "N*m",
    "e": "1", "excitation": "1", "activation": "1", "vM_tilde": "1", "f_L": "1", "actuator_torque": "N*m|N",
}

DESCRIPTIONS = {
    "q": "generalized coordinates", "qd": "generalized velocities", "qdd": "generalized accelerations",
    "tau": "generalized forces the actuators supply (inverse dynamics incl. contact)",
    "a": "muscle activations (state)", "da": "activation time derivatives (control)",
    "ft": "normalized tendon force F_T/F_max", "dft": "time derivative of normalized tendon force",
    "a_act": "trunk actuator activations", "e_act": "trunk actuator excitations",
    "a_syn": "synergy activations", "da_syn": "synergy activation derivatives",
    "a_fb_force": "spastic force-feedback activation", "a_fb_rate": "spastic force-rate-feedback activation",
    "grf_l": "ground reaction force on the left foot, ground frame",
    "grf_r": "ground reaction force on the right foot, ground frame",
    "grm_l": "ground reaction moment on the left foot about the ground origin",
    "grm_r": "ground reaction moment on the right foot about the ground origin",
    "a_ff": "feed-forward muscle activation", "a_tot": "total muscle activation (feed-forward + feedback)",
    "tendon_force": "tendon force", "metabolic_rate": "metabolic rate per muscle (Bhargava 2004, smooth)",
    "hill_residual": "Hill equilibrium residual", "lMT": "muscle-tendon length", "vMT": "muscle-tendon velocity",
    "lM_tilde": "normalized fibre length", "vM": "fibre velocity", "Fpass": "passive fibre force",
    "passive_torque": "passive joint torques", "muscle_moment": "sum of muscle moments per coordinate",
    "e": "muscle excitations (control)", "excitation": "muscle excitations", "activation": "muscle activations",
    "vM_tilde": "normalized fibre velocity", "f_L": "active force-length multiplier",
    "actuator_torque": "coordinate actuator torques per coordinate",
}

_COORD_OUT = ("tau", "muscle_moment", "actuator_torque")
_MUSCLE_OUT = ("a_ff", "a_tot", "tendon_force", "metabolic_rate", "hill_residual", "lMT", "vMT",
               "lM_tilde", "vM", "Fpass", "excitation", "activation", "vM_tilde", "f_L")


@dataclass
class Quantity:
    """One quantity: ``values`` (N,) or (N, C) in ``units``, labelled along ``dim``.

    ``end``: value at the end mesh point N (states only), (C,) or scalar.
    """

    values: np.ndarray
    units: str
    dim: str | None
    description: str = ""
    end: np.ndarray | None = None


@dataclass
class GaitTrajectory:
    """Named, unit-tagged quantities of one gait cycle on the N mesh points.

    ``time``: (N,) s; ``tf``: cycle duration, s; ``labels``: dim name → labels; ``mass``: kg;
    ``forward_coordinate``: the walking-direction translation (m).
    """

    time: np.ndarray
    tf: float
    labels: dict[str, tuple[str, ...]]
    quantities: dict[str, Quantity]
    mass: float
    forward_coordinate: str
    name: str = ""
    attrs: dict = field(default_factory=dict)

    # ------------------------------------------------------------------ access
    @property
    def n(self) -> int:
        return int(self.time.size)

    @property
    def coordinates(self) -> tuple[str, ...]:
        return self.labels["coordinate"]

    @property
    def muscles(self) -> tuple[str, ...]:
        return self.labels["muscle"]

    def __contains__(self, name: str) -> bool:
        return name in self.quantities

    def __getitem__(self, name: str) -> np.ndarray:
        return self.quantities[name].values

    def column(self, name: str, label: str) -> np.ndarray:
        """(N,) column ``label`` of quantity ``name`` (its units)."""
        qn = self.quantities[name]
        return qn.values[:, self.labels[qn.dim].index(label)]

    def q_deg(self) -> np.ndarray:
        """(N, 21) coordinates with rotations in deg, translations in m."""
        f = np.array([1.0 if is_translation(c) else 180.0 / np.pi for c in self.coordinates])
        return self["q"] * f

    def forward_position(self) -> np.ndarray:
        """(N+1,) forward translation at mesh points 0 … N, m."""
        q = self.quantities["q"]
        i = self.coordinates.index(self.forward_coordinate)
        return np.append(q.values[:, i], q.end[i])

    def cycle(self, side: str, threshold: float = HEEL_STRIKE_THRESHOLD_N) -> CycleReconstruction:
        """Cycle from heel strike of ``side`` ('r'/'l'), vertical GRF threshold in N
        (docs/formulation.md, "Gait measures")."""
        return reconstruct_cycle(self[f"grf_{side}"][:, 1], self.forward_position(), side, threshold)

    # ------------------------------------------------------------------ build
    @classmethod
    def from_solution(cls, gp, nlp, w, name: str = "") -> "GaitTrajectory":
        """Gather ``nlp.unpack(w)`` and ``nlp.outputs(w)`` of problem ``gp`` (a GaitProblem)."""
        sysm = gp.system
        u = nlp.unpack(w)
        outs = nlp.outputs(w)
        N = nlp.layout.N
        labels: dict[str, tuple[str, ...]] = {
            "coordinate": tuple(sysm.coordinates), "muscle": tuple(sysm.muscles), "axis": AXES,
            "passive_coordinate": tuple(sysm.passive_coordinates)}
        if sysm.torque_actuators:
            labels["torque_actuator"] = tuple(sysm.torque_actuators)

        def dim_for(name: str, labs) -> str:
            labs = tuple(labs)
            for d, known in labels.items():
                if known == labs:
                    return d
            d = "spastic_muscle" if name in ("a_fb_force", "a_fb_rate") else f"{name}_label"
            labels.setdefault(d, labs)
            return d

        q: dict[str, Quantity] = {}
        blocks = nlp.layout.blocks
        for kind in ("states", "controls"):
            for bname, arr in u[kind].items():
                arr = np.asarray(arr, dtype=float)
                d = dim_for(bname, blocks[bname].labels)
                end = arr[:, N].copy() if kind == "states" else None
                q[bname] = Quantity(arr[:, :N].T.copy(), UNITS.get(bname, "unknown"), d,
                                    DESCRIPTIONS.get(bname, ""), end)
        params = {k: np.asarray(v, float).reshape(-1) for k, v in u["parameters"].items()}
        for oname, arr in outs.items():
            if oname in q:
                continue  # feedback activations are also states
            arr = np.asarray(arr, dtype=float)
            if oname in _COORD_OUT:
                d = "coordinate"
            elif oname in _MUSCLE_OUT:
                d = "muscle"
            elif oname.startswith(("grf_", "grm_", "point_")):
                d = "axis"
            elif oname == "passive_torque":
                d = "passive_coordinate"
            else:
                d = dim_for(oname, [f"{oname}_{i}" for i in range(arr.shape[0])])
            if arr.shape != (len(labels[d]), N):
                raise ValueError(f"output {oname} has shape {arr.shape}, expected ({len(labels[d])}, {N})")
            units = "m" if oname.startswith("point_") else UNITS.get(oname, "unknown")
            desc = f"ground position of body point {oname[6:]}" if oname.startswith("point_") \
                else DESCRIPTIONS.get(oname, "")
            q[oname] = Quantity(arr.T.copy(), units, d, desc)
        st = gp.settings
        attrs = {"mesh_intervals": N, "synergies": int(st.synergies), "spasticity": bool(st.spasticity),
                 "track_td": bool(st.track_td), "imposed_speed_m_per_s": float(st.speed),
                 "system": sysm.name, "parameters": json.dumps({k: v.tolist() for k, v in params.items()})}
        return cls(time=np.asarray(u["t_mesh"], float)[:N].copy(), tf=float(u["tf"]), labels=labels,
                   quantities=q, mass=float(sysm.mass), forward_coordinate=sysm.forward_coordinate,
                   name=name, attrs=attrs)

    # ------------------------------------------------------------------ xarray / NetCDF
    def to_xarray(self):
        """``xarray.Dataset``: each quantity as a variable on (time[, dim]); state end values as
        ``<name>_end`` on (dim,); ``coordinate_units`` per coordinate; attrs with units."""
        import xarray as xr

        coords = {"time": ("time", self.time, {"units": "s", "long_name": "mesh time t_k = k*tf/N"})}
        for d, labs in self.labels.items():
            coords[d] = (d, np.array(labs, dtype=object))
        coords["coordinate_units"] = ("coordinate", np.array(
            ["m" if is_translation(c) else "rad" for c in self.coordinates], dtype=object))
        data = {}
        for name, qn in self.quantities.items():
            dims = ("time",) if qn.dim is None else ("time", qn.dim)
            attrs = {"units": qn.units, "long_name": qn.description or name}
            data[name] = (dims, qn.values, attrs)
            if qn.end is not None:
                data[f"{name}_end"] = (() if qn.dim is None else (qn.dim,), qn.end,
                                       {"units": qn.units, "long_name": f"{name} at the end mesh point N"})
        attrs = {"tf_s": self.tf, "mass_kg": self.mass, "forward_coordinate": self.forward_coordinate,
                 "name": self.name, "mesh_points": "k = 0..N-1 (t_k = k*tf/N); *_end is mesh point N"}
        for k, v in self.attrs.items():
            attrs[k] = v if isinstance(v, (str, int, float)) and not isinstance(v, bool) else json.dumps(v)
        return xr.Dataset(data, coords=coords, attrs=attrs)

    def write_netcdf(self, path: str | os.PathLike) -> Path:
        """Write :meth:`to_xarray` as NetCDF-4 (engine h5netcdf), atomically: the file is made in
        memory and written by :func:`~predgait.data.motion.atomic_write_bytes`, so a full disk
        is an OSError naming ``path`` (HDF5 writing to the disk itself fails with a RuntimeError
        and crashes the interpreter at exit)."""
        import io

        from ..data.motion import atomic_write_bytes

        import dask

        buf = io.BytesIO()
        # xarray takes a write lock named after the target from the active dask scheduler; inside
        # a Dask worker that would be a distributed lock, which cannot be named by a buffer
        with dask.config.set(scheduler="synchronous"):
            self.to_xarray().to_netcdf(buf, engine="h5netcdf")
        return atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def from_xarray(cls, ds) -> "GaitTrajectory":
        """Inverse of :meth:`to_xarray`."""
        labels = {d: tuple(str(x) for x in ds[d].values) for d in ds.dims if d != "time"}
        q = {}
        for name, var in ds.data_vars.items():
            if name.endswith("_end") and name[:-4] in ds.data_vars:
                continue
            dim = var.dims[1] if len(var.dims) > 1 else None
            end = ds[f"{name}_end"].values.copy() if f"{name}_end" in ds.data_vars else None
            q[name] = Quantity(var.values.copy(), str(var.attrs.get("units", "unknown")), dim,
                               str(var.attrs.get("long_name", "")), end)
        own = {"tf_s", "mass_kg", "forward_coordinate", "name", "mesh_points"}
        attrs = {k: v for k, v in ds.attrs.items() if k not in own}
        return cls(time=ds["time"].values.copy(), tf=float(ds.attrs["tf_s"]), labels=labels, quantities=q,
                   mass=float(ds.attrs["mass_kg"]), forward_coordinate=str(ds.attrs["forward_coordinate"]),
                   name=str(ds.attrs.get("name", "")), attrs=attrs)


def read_netcdf(path: str | os.PathLike) -> GaitTrajectory:
    """Read a file written by :meth:`GaitTrajectory.write_netcdf`.

    Raises DataError naming ``path`` when the file is missing, truncated or corrupt, or is a
    NetCDF file without the variables and attributes of a trajectory."""
    from ..errors import DataError

    ds = _load_dataset(path)
    try:
        return GaitTrajectory.from_xarray(ds)
    except KeyError as exc:
        raise DataError(path, "not a predgait trajectory file (missing variable or attribute)",
                        field=str(exc.args[0]) if exc.args else None) from None
    except (ValueError, TypeError, IndexError) as exc:
        raise DataError(path, f"not a predgait trajectory file: {exc}") from None


def _load_dataset(path: str | os.PathLike):
    """The whole NetCDF-4 file at ``path`` as an in-memory ``xarray.Dataset``; DataError if unreadable."""
    import xarray as xr

    from ..errors import DataError

    try:
        with xr.open_dataset(path, engine="h5netcdf") as ds:
            return ds.load()
    except FileNotFoundError:
        raise DataError(path, "file not found") from None
    except (OSError, ValueError, RuntimeError) as exc:
        raise DataError(path, f"cannot read the trajectories (truncated or corrupt NetCDF file): {exc}") from None
