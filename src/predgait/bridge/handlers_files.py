"""Bridge handlers that read motion and GRF files with OpenSim's own readers.

They check that files predgait writes are loadable by OpenSim and map onto a model. Times in
s; coordinate values as stored in the file (deg or rad per ``in_degrees`` for rotational
coordinates, m for translational); forces N, points m, torques N·m.
"""
from __future__ import annotations

import math

import numpy as np
import opensim as osim

from ._osim import MOTION_TYPES, load_model
from .registry import handler


def _read_table(path: str):
    """``(labels, time T, data T×C, metadata dict)`` via ``TimeSeriesTable`` (Storage fallback)."""
    try:
        t = osim.TimeSeriesTable(str(path))
        labels = list(t.getColumnLabels())
        time = np.array(list(t.getIndependentColumn()), dtype=float)
        data = t.getMatrix().to_numpy().reshape(len(time), len(labels)) if labels else np.zeros((len(time), 0))
        meta = {str(k): t.getTableMetaDataAsString(k) for k in t.getTableMetaDataKeys()}
        meta["_reader"] = "TimeSeriesTable"
        return labels, time, np.array(data, dtype=float), meta
    except Exception as exc:  # noqa: BLE001 - old formats: let Storage try, report both
        first = str(exc)
    try:
        s = osim.Storage(str(path))
    except Exception as exc:  # noqa: BLE001
        raise RuntimeError(f"OpenSim cannot read {path}: TimeSeriesTable: {first}; Storage: {exc}") from exc
    lab = s.getColumnLabels()
    labels = [lab.get(i) for i in range(1, lab.getSize())]
    n = s.getSize()
    time = np.array([s.getStateVector(i).getTime() for i in range(n)])
    data = np.array([[s.getStateVector(i).getData().get(j) for j in range(len(labels))] for i in range(n)])
    return labels, time, data.reshape(n, len(labels)), {"inDegrees": "yes" if s.isInDegrees() else "no",
                                                        "_reader": "Storage", "_tst_error": first}


@handler("load_motion", version="1")
def load_motion(model_path: str, mot_path: str) -> dict:
    """Read ``mot_path`` and map its columns onto the model's coordinates.

    A column matches a coordinate if its label is the plain coordinate name or the full path
    ``/jointset/<joint>/<coordinate>/value``; ``.../speed`` columns are reported as speeds.

    Returns ``labels`` (all data columns), ``time`` T (s), ``time_range`` 2 (s), ``n_rows``,
    ``coordinates`` k (matched names, file order), ``columns`` k (their labels), ``values``
    T×k (as stored), ``values_si`` T×k (rotational columns converted to rad if in degrees),
    ``speed_coordinates``/``speeds`` T×k2 (as stored), ``unmatched`` (labels mapping to no
    coordinate), ``missing`` (model coordinates absent from the file), ``in_degrees`` bool,
    ``in_degrees_source`` ('header' | 'Storage default'), ``reader``.
    """
    model, _state = load_model(model_path)
    cs = model.getCoordinateSet()
    coords = [cs.get(i) for i in range(cs.getSize())]
    by_label = {}
    for c in coords:
        by_label[c.getName()] = (c, "value")
        by_label[c.getAbsolutePathString() + "/value"] = (c, "value")
        by_label[c.getAbsolutePathString() + "/speed"] = (c, "speed")
    labels, time, data, meta = _read_table(mot_path)
    if "inDegrees" in meta:
        in_deg, source = meta["inDegrees"].strip().lower() in ("yes", "true", "1"), "header"
    else:
        in_deg, source = bool(osim.Storage(str(mot_path)).isInDegrees()), "Storage default"
    val_cols, spd_cols, unmatched = [], [], []
    for j, lab in enumerate(labels):
        hit = by_label.get(lab)
        if hit is None:
            unmatched.append(lab)
        else:
            (val_cols if hit[1] == "value" else spd_cols).append((j, hit[0]))
    found = {c.getName() for _, c in val_cols}
    values = data[:, [j for j, _ in val_cols]]
    values_si = values.copy()
    if in_deg:
        for k, (_, c) in enumerate(val_cols):
            if MOTION_TYPES.get(int(c.getMotionType())) == "rotational":
                values_si[:, k] *= math.pi / 180.0
    return {"labels": labels, "time": time,
            "time_range": np.array([time[0], time[-1]]) if len(time) else np.zeros(2),
            "n_rows": int(len(time)), "coordinates": [c.getName() for _, c in val_cols],
            "columns": [labels[j] for j, _ in val_cols], "values": values, "values_si": values_si,
            "speed_coordinates": [c.getName() for _, c in spd_cols],
            "speeds": data[:, [j for j, _ in spd_cols]], "unmatched": unmatched,
            "missing": [c.getName() for c in coords if c.getName() not in found],
            "in_degrees": bool(in_deg), "in_degrees_source": source, "reader": meta["_reader"]}


def _vec3_groups(labels) -> list[str]:
    """Prefixes p with columns p+'x', p+'y', p+'z' (in label order)."""
    s = set(labels)
    out = []
    for lab in labels:
        if lab.endswith("x") and lab[:-1] + "y" in s and lab[:-1] + "z" in s and lab[:-1] not in out:
            out.append(lab[:-1])
    return out


@handler("load_grf", version="1")
def load_grf(model_path: str | None, mot_path: str, xml: str | None = None, times=None) -> dict:
    """Read a GRF ``.mot`` as ExternalLoads data (and check it against an ExternalLoads ``xml``).

    Returns ``labels``, ``time`` T (s), ``data`` T×C, ``time_range`` 2, ``in_degrees``,
    ``vec3_groups`` (prefixes with x/y/z columns, as ExternalForce identifiers use them),
    ``reader``. With ``xml``: ``external_forces``, a list of {name, applied_to_body,
    force_expressed_in_body, point_expressed_in_body, force_identifier, point_identifier,
    torque_identifier, missing_columns}. With ``xml`` and a model: the loads (data source =
    this file's Storage) are added to the model and ``initSystem`` run (validates bodies and
    identifiers); then for ``times`` (default: 5 times spread over the file) each force gives
    ``force_at`` / ``point_at`` / ``torque_at`` arrays of shape F×len(times)×3, as OpenSim
    interpolates them, plus ``times``.
    """
    labels, time, data, meta = _read_table(mot_path)
    out = {"labels": labels, "time": time, "data": data,
           "time_range": np.array([time[0], time[-1]]) if len(time) else np.zeros(2),
           "in_degrees": meta.get("inDegrees", "").strip().lower() in ("yes", "true", "1"),
           "vec3_groups": _vec3_groups(labels), "reader": meta["_reader"]}
    if xml is None:
        return out
    loads = osim.ExternalLoads(str(xml), True)
    labset = set(labels)
    forces = []
    for i in range(loads.getSize()):
        ef = loads.get(i)
        ids = {"force_identifier": ef.getForceIdentifier(), "point_identifier": ef.getPointIdentifier(),
               "torque_identifier": ef.getTorqueIdentifier()}
        missing = [p + a for p in ids.values() if p for a in "xyz" if p + a not in labset]
        forces.append({"name": ef.getName(), "applied_to_body": ef.get_applied_to_body(),
                       "force_expressed_in_body": ef.get_force_expressed_in_body(),
                       "point_expressed_in_body": ef.get_point_expressed_in_body(),
                       **ids, "missing_columns": missing})
    out["external_forces"] = forces
    bad = {f["name"]: f["missing_columns"] for f in forces if f["missing_columns"]}
    if bad:
        raise ValueError(f"{mot_path}: columns required by {xml} are missing: {bad}")
    if model_path is None:
        return out
    model = osim.Model(str(model_path))
    storage = osim.Storage(str(mot_path))
    efs = []
    for i in range(loads.getSize()):
        ef = loads.get(i).clone()
        ef.setDataSource(storage)
        model.addForce(ef)
        efs.append(ef)
    model.initSystem()
    ts = np.linspace(time[0], time[-1], 5) if times is None else np.asarray(times, float).reshape(-1)
    res = {k: np.zeros((len(efs), len(ts), 3)) for k in ("force_at", "point_at", "torque_at")}
    for i, ef in enumerate(efs):
        for k, t in enumerate(ts):
            for key, getter, has in (("force_at", ef.getForceAtTime, True),
                                     ("point_at", ef.getPointAtTime, ef.appliesForce() and bool(ef.getPointIdentifier())),
                                     ("torque_at", ef.getTorqueAtTime, bool(ef.getTorqueIdentifier()))):
                if has:
                    v = getter(float(t))
                    res[key][i, k] = [v.get(0), v.get(1), v.get(2)]
                else:
                    res[key][i, k] = np.nan
    out.update(res)
    out["times"] = ts
    return out
