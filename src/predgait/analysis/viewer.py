"""A self-contained 3D viewer of predicted gait cycles (one HTML file, offline, no server).

:func:`viewer_scene` turns a result folder and its model's display data
(:class:`ViewerModel`) into the frames of one cycle, started at right heel strike:

* body poses (ground frame, m and unit quaternions) from the model's own kinematics
  (:class:`~predgait.physics.skeleton.Skeleton` on the whole ``.osim``, its locked and coupled
  coordinates included) at the mesh points 0 … N;
* the bone meshes the ``.osim`` references (:mod:`predgait.osim.display`), decimated to at most
  ``max_triangles`` triangles each and quantized to 16 bits over their bounding box;
* muscles as lines through their path points (fixed and moving points; a conditional point
  only while its coordinate is in range), coloured by activation (0 blue … 1 red);
* the contact spheres, and each foot's GRF as an arrow from its centre of pressure
  (0.5 m per body weight).

:func:`write_viewer` writes scenes into one HTML page with three.js (vendored, minified, MIT
licence, ``vendor/three/``). Several scenes play side by side in sync, in real time or by %
of the gait cycle; the controls are play/pause, speed, scrub, the number of cycles to loop
(the model advances by its stride each cycle) and sagittal, frontal or free cameras. See
``docs/viewer.md``.
"""
from __future__ import annotations

import base64
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from ..data.mesh import decimate, read_mesh
from ..errors import DataError
from ..osim.display import display_geometry
from ..osim.reader import read_osim
from .compare_figures import load_result
from .export import centre_of_pressure

__all__ = ["ViewerModel", "viewer_scene", "write_viewer", "GRF_METRES_PER_BW"]

VENDOR = Path(__file__).with_name("vendor") / "three"
TEMPLATE = Path(__file__).with_name("viewer_template.html")
#: Length of a GRF arrow per body weight of force (m).
GRF_METRES_PER_BW = 0.5
#: Vertical GRF (N) below which a foot has no centre of pressure and no arrow.
MIN_ARROW_FORCE_N = 10.0


@dataclass(frozen=True)
class ViewerModel:
    """What the viewer draws of a run's model: the ``.osim`` file (bodies, meshes, muscle paths)
    and the contact spheres as (body, centre (3,) m in the body frame, radius m)."""

    osim: Path
    spheres: tuple[tuple[str, tuple[float, float, float], float], ...] = ()
    label: str = ""


@dataclass
class _MeshCache:
    """Decimated, quantized meshes shared by all scenes of one page, keyed by file path."""

    max_triangles: int
    meshes: dict = field(default_factory=dict)

    def add(self, path: Path) -> str:
        key = str(path)
        if key not in self.meshes:
            v, t = decimate(*read_mesh(path), self.max_triangles)
            lo, hi = v.min(axis=0), v.max(axis=0)
            span = np.where(hi - lo > 0, hi - lo, 1.0)
            qv = np.round((v - lo) / span * 65535).astype("<u2")
            it = t.astype("<u2" if len(v) < 65536 else "<u4")
            self.meshes[key] = {"lo": lo.tolist(), "span": span.tolist(), "v": _b64(qv),
                                "t": _b64(it), "wide": bool(len(v) >= 65536), "triangles": int(len(t))}
        return key


def _b64(a: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(a).tobytes()).decode("ascii")


def _quaternions(R: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions (x, y, z, w) of rotation matrices (..., 3, 3)."""
    m = R.reshape(-1, 3, 3)
    out = np.empty((m.shape[0], 4))
    for i, r in enumerate(m):
        tr = np.trace(r)
        if tr > 0:
            s = 2.0 * np.sqrt(tr + 1.0)
            out[i] = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s]
        else:
            j = int(np.argmax(np.diag(r)))
            k, l = (j + 1) % 3, (j + 2) % 3
            s = 2.0 * np.sqrt(1.0 + r[j, j] - r[k, k] - r[l, l])
            q = np.empty(4)
            q[j] = 0.25 * s
            q[k] = (r[k, j] + r[j, k]) / s
            q[l] = (r[l, j] + r[j, l]) / s
            q[3] = (r[l, k] - r[k, l]) / s
            out[i] = q
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    return out.reshape(R.shape[:-2] + (4,))


def _frames(traj, start: int) -> tuple[np.ndarray, np.ndarray, float]:
    """(N+1, C) coordinates of the cycle started at mesh index ``start``, with the forward
    coordinate continuous (the wrapped part advanced by the cycle's displacement), the (N+1,)
    times (s) and the stride (m)."""
    N = traj.n
    q = np.vstack([traj["q"], traj.quantities["q"].end.reshape(1, -1)])
    i = traj.coordinates.index(traj.forward_coordinate)
    stride = float(q[N, i] - q[0, i])
    idx = (np.arange(N + 1) + start) % N
    out = q[idx].copy()
    wrapped = (np.arange(N + 1) + start) >= N
    out[wrapped, i] += stride
    out[:, i] -= out[0, i]
    return out, np.linspace(0.0, traj.tf, N + 1), stride


def _pose_function(model, names: Sequence[str]):
    """casadi Function (q of ``names``) -> stacked (R_b, p_b) of every body, and the body list."""
    import casadi as ca

    from ..physics.skeleton import Skeleton

    skel = Skeleton(model)
    bodies = [b for b in skel.body_names if b != "ground"]
    outs = [ca.vertcat(ca.reshape(skel.body_rotation(b), 9, 1), skel.body_origin(b)) for b in bodies]
    return ca.Function("poses", [skel.q], [ca.horzcat(*outs)]), bodies, skel.coordinate_names


def _full_q(frames: np.ndarray, names: Sequence[str], model, coords: Sequence[str]) -> np.ndarray:
    """(F, n) independent coordinates of the model: the result's where it has them, else the
    model's default value (a locked toe, say)."""
    col = {c: j for j, c in enumerate(names)}
    out = np.empty((frames.shape[0], len(coords)))
    for j, c in enumerate(coords):
        out[:, j] = frames[:, col[c]] if c in col else model.coordinates[c].default_value
    return out


def _path_points(model, muscles: Sequence[str], poses: dict, qfull: np.ndarray, coords) -> tuple[list, np.ndarray]:
    """Per drawn muscle its number of points, and (F, P, 3) ground positions (m)."""
    col = {c: j for j, c in enumerate(coords)}
    counts, pts = [], []
    by_name = {m.name: m for m in model.muscles}
    for name in muscles:
        mus = by_name.get(name)
        if mus is None:
            continue
        seq = []
        for p in mus.path:
            if p.body not in poses:
                continue
            R, o = poses[p.body]
            c = qfull[:, col[p.coordinate]] if p.coordinate in col else None
            if p.kind == "moving" and c is not None:
                loc = np.stack([np.array([float(f(v)) if f is not None else p.location[k] for v in c])
                                for k, f in enumerate((p.x_function, p.y_function, p.z_function))], axis=1)
            else:
                loc = np.broadcast_to(p.location, (qfull.shape[0], 3))
            pos = np.einsum("fij,fj->fi", R, loc) + o
            if p.kind == "conditional" and c is not None and seq:
                inside = (c >= p.range[0]) & (c <= p.range[1])
                pos = np.where(inside[:, None], pos, seq[-1])
            seq.append(pos)
        if len(seq) >= 2:
            counts.append((name, len(seq)))
            pts += seq
    arr = np.stack(pts, axis=1) if pts else np.zeros((qfull.shape[0], 0, 3))
    return counts, arr


def viewer_scene(folder: str | os.PathLike, vm: ViewerModel, cache: _MeshCache) -> dict:
    """The viewer data of the result in ``folder`` (JSON-able; arrays as base64 float32)."""
    folder = Path(folder)
    traj, summary = load_result(folder)
    model = read_osim(vm.osim)
    fn, bodies, coords = _pose_function(model, traj.coordinates)
    cycle = traj.cycle("r")
    start = cycle.start if cycle.found else 0
    frames, times, stride = _frames(traj, start)
    qfull = _full_q(frames, traj.coordinates, model, coords)
    raw = np.asarray(fn.map(qfull.shape[0])(qfull.T)).reshape(12, len(bodies), -1, order="F")
    R = np.transpose(raw[:9].reshape(3, 3, len(bodies), -1, order="F"), (3, 2, 0, 1))   # (F, B, 3, 3)
    p = np.transpose(raw[9:], (2, 1, 0))                                               # (F, B, 3)
    poses = {b: (R[:, i], p[:, i]) for i, b in enumerate(bodies)}
    geoms, missing = [], []
    for ref in display_geometry(vm.osim):
        if ref.body not in poses:
            continue
        if ref.path is None:
            missing.append(ref.file)
            continue
        key = cache.add(ref.path)
        geoms.append({"body": bodies.index(ref.body), "mesh": key, "scale": [float(s) for s in ref.scale],
                      "quat": _quaternions(ref.rotation).tolist(), "pos": [float(x) for x in ref.translation],
                      "color": [float(c) for c in ref.color]})
    counts, mpts = _path_points(model, traj.muscles, poses, qfull, coords)
    order = (np.arange(traj.n + 1) + start) % traj.n
    act_name = "a_tot" if "a_tot" in traj else "a"    # the activation the EMG figures show
    act = traj[act_name][order][:, [traj.muscles.index(n) for n, _ in counts]] if act_name in traj else \
        np.full((traj.n + 1, len(counts)), -1.0)
    sph = np.stack([np.einsum("fij,j->fi", poses[b][0], np.asarray(c)) + poses[b][1]
                    for b, c, _ in vm.spheres], axis=1) if vm.spheres else np.zeros((len(times), 0, 3))
    weight = traj.mass * 9.81
    grf = []
    i_fwd = traj.coordinates.index(traj.forward_coordinate)
    shift = frames[:, i_fwd] - np.append(traj["q"][:, i_fwd], traj.quantities["q"].end[i_fwd])[order]
    for side in ("r", "l"):
        if f"grf_{side}" not in traj:
            continue
        F, M = traj[f"grf_{side}"][order], traj[f"grm_{side}"][order]
        cop, _ = centre_of_pressure(F, M)
        cop[:, 0] += shift
        on = np.abs(F[:, 1]) >= MIN_ARROW_FORCE_N
        grf.append(np.where(on[:, None], np.hstack([cop, F / weight]), np.nan))
    parents = _bone_lines(model, bodies)
    return {
        "label": vm.label or folder.name, "folder": str(folder), "tf": float(traj.tf), "stride": stride,
        "times": times.tolist(), "bodies": bodies, "bones": parents,
        "pos": _b64(p.astype("<f4")), "quat": _b64(_quaternions(R).astype("<f4")),
        "geoms": geoms, "missing_meshes": sorted(set(missing)),
        "muscles": [n for n, _ in counts], "muscle_counts": [k for _, k in counts],
        "muscle_pts": _b64(mpts.astype("<f4")), "act": _b64(np.asarray(act, dtype="<f4")),
        "spheres": [float(r) for _, _, r in vm.spheres], "sphere_pos": _b64(sph.astype("<f4")),
        "grf": _b64(np.stack(grf, axis=1).astype("<f4")) if grf else "", "grf_sides": len(grf),
        "status": summary.get("status", ""), "body_weight_N": weight,
        "metres_per_bw": GRF_METRES_PER_BW,
    }


def _bone_lines(model, bodies: Sequence[str]) -> list[list[int]]:
    """(child, parent) body-index pairs, for the stick figure drawn where meshes are missing."""
    idx = {b: i for i, b in enumerate(bodies)}
    return [[idx[j.child], idx[j.parent]] for j in model.joints if j.child in idx and j.parent in idx]


def _vendored() -> str:
    path = VENDOR / "three-viewer.min.js"
    if not path.is_file():
        raise DataError(path, "the vendored three.js build is missing from the installation")
    return path.read_text(encoding="utf-8")


def viewer_html(scenes: list[dict], meshes: dict, title: str = "predgait viewer") -> str:
    """The page (str) that plays ``scenes`` side by side."""
    data = json.dumps({"scenes": scenes, "meshes": meshes, "title": title}, separators=(",", ":"))
    page = TEMPLATE.read_text(encoding="utf-8")
    return (page.replace("__TITLE__", title)
                .replace("/*__THREE__*/", _vendored().replace("</script", "<\\/script"))
                .replace("__DATA__", data.replace("</", "<\\/")))


def write_viewer(folders: Sequence[str | os.PathLike], models: Sequence[ViewerModel], out: str | os.PathLike,
                 max_triangles: int = 2500, title: str = "predgait viewer") -> Path:
    """Write the viewer of the result ``folders`` (each drawn with its ``models`` entry) to ``out``."""
    from ..data.motion import atomic_write_text

    if len(folders) != len(models):
        raise ValueError("one ViewerModel per folder")
    cache = _MeshCache(max_triangles)
    scenes = [viewer_scene(f, m, cache) for f, m in zip(folders, models)]
    out = Path(out)
    atomic_write_text(out, viewer_html(scenes, cache.meshes, title))
    return out
