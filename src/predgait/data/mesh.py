"""Surface meshes of bones for display: VTK XML PolyData (``.vtp``) and Wavefront ``.obj``.

:func:`read_mesh` returns vertices (n, 3) in the file's units (OpenSim's meshes are in m) and
triangles (m, 3) as vertex indices; polygons with more than 3 vertices are split into fans.
VTP data arrays may be ``ascii`` or inline ``binary`` (base64, optionally zlib-compressed, as
VTK writes them); ``appended`` data is refused with a DataError naming the file.
:func:`decimate` reduces a mesh to a target number of triangles (quadric edge collapse, the
fast-simplification library).
"""
from __future__ import annotations

import base64
import re
import struct
import xml.etree.ElementTree as ET
import zlib
from pathlib import Path

import numpy as np

from ..errors import DataError

__all__ = ["read_mesh", "decimate"]

_VTK_TYPES = {"Float32": "<f4", "Float64": "<f8", "Int8": "<i1", "UInt8": "<u1", "Int16": "<i2",
              "UInt16": "<u2", "Int32": "<i4", "UInt32": "<u4", "Int64": "<i8", "UInt64": "<u8"}


def _binary(text: str, dtype: str, header: str, compressed: bool, path: Path) -> np.ndarray:
    hsize = 8 if header == "UInt64" else 4
    hfmt = "<Q" if hsize == 8 else "<I"
    raw = base64.b64decode("".join(text.split()))
    if not compressed:
        (nbytes,) = struct.unpack(hfmt, raw[:hsize])
        return np.frombuffer(raw[hsize:hsize + nbytes], dtype=dtype)
    nblocks = struct.unpack(hfmt, raw[:hsize])[0]
    head = struct.unpack("<" + hfmt[1] * (3 + nblocks), raw[:hsize * (3 + nblocks)])
    sizes = head[3:]
    # VTK base64-encodes the header and the compressed blocks separately
    hlen = 4 * -(-hsize * (3 + nblocks) // 3)
    body = base64.b64decode("".join(text.split())[hlen:])
    out, pos = [], 0
    for s in sizes:
        out.append(zlib.decompress(body[pos:pos + s]))
        pos += s
    return np.frombuffer(b"".join(out), dtype=dtype)


def _array(el: ET.Element, root: ET.Element, path: Path) -> np.ndarray:
    dtype = _VTK_TYPES.get(el.get("type", ""))
    if dtype is None:
        raise DataError(path, f"unsupported DataArray type {el.get('type')!r}", field=el.get("Name") or "DataArray")
    fmt = el.get("format", "ascii")
    text = el.text or ""
    if fmt == "ascii":
        return np.array(text.split(), dtype=float).astype(dtype)
    if fmt == "binary":
        return _binary(text, dtype, root.get("header_type", "UInt32"), root.get("compressor") is not None, path)
    raise DataError(path, f"DataArray format {fmt!r} is not supported (ascii or binary)",
                    field=el.get("Name") or "DataArray")


def _vtp(path: Path) -> tuple[np.ndarray, np.ndarray]:
    try:
        data = path.read_bytes()
        if re.search(rb"<!\s*(DOCTYPE|ENTITY)", data, re.IGNORECASE):
            raise DataError(path, "declares a DOCTYPE or entities: not read", field="VTKFile")
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        raise DataError(path, f"malformed XML: {exc}", field="VTKFile") from None
    piece = root.find("PolyData/Piece")
    if piece is None:
        raise DataError(path, "no PolyData/Piece element", field="PolyData")
    pts = piece.find("Points/DataArray")
    conn = piece.find("Polys/DataArray[@Name='connectivity']")
    offs = piece.find("Polys/DataArray[@Name='offsets']")
    if int(piece.get("NumberOfStrips", "0") or 0) > 0:
        raise DataError(path, "triangle strips are not read (Polys only)", field="Strips")
    if pts is None or conn is None or offs is None:
        raise DataError(path, "needs Points and Polys (connectivity, offsets)", field="Piece")
    v = _array(pts, root, path).astype(float).reshape(-1, 3)
    c = _array(conn, root, path).astype(np.int64)
    o = _array(offs, root, path).astype(np.int64)
    tris, start = [], 0
    for end in o:
        poly = c[start:end]
        tris += [(poly[0], poly[i], poly[i + 1]) for i in range(1, len(poly) - 1)]
        start = end
    t = np.array(tris, dtype=np.int64).reshape(-1, 3)
    if t.size and (t.min() < 0 or t.max() >= len(v)):
        raise DataError(path, "polygon indices outside the point list", field="Polys")
    return v, t


def _obj(path: Path) -> tuple[np.ndarray, np.ndarray]:
    v, t = [], []
    for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "v":
            v.append([float(x) for x in parts[1:4]])
        elif parts[0] == "f":
            idx = [int(p.split("/")[0]) for p in parts[1:]]
            idx = [i - 1 if i > 0 else len(v) + i for i in idx]
            t += [(idx[0], idx[i], idx[i + 1]) for i in range(1, len(idx) - 1)]
    return np.array(v, dtype=float).reshape(-1, 3), np.array(t, dtype=np.int64).reshape(-1, 3)


def read_mesh(path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (n, 3) and triangles (m, 3) of the ``.vtp`` or ``.obj`` file at ``path``."""
    path = Path(path)
    readers = {".vtp": _vtp, ".obj": _obj}
    fn = readers.get(path.suffix.lower())
    if fn is None:
        raise DataError(path, f"mesh format {path.suffix!r} is not supported ({', '.join(readers)})", field="mesh_file")
    try:
        return fn(path)
    except OSError as exc:
        raise DataError(path, f"cannot read the mesh: {exc.strerror or exc}", field="mesh_file") from None
    except (ValueError, struct.error, zlib.error) as exc:
        raise DataError(path, f"corrupt mesh data: {exc}", field="mesh_file") from None


def decimate(vertices: np.ndarray, triangles: np.ndarray, max_triangles: int) -> tuple[np.ndarray, np.ndarray]:
    """The mesh with at most about ``max_triangles`` triangles (unchanged if already smaller)."""
    if len(triangles) <= max_triangles:
        return vertices, triangles
    import fast_simplification

    v, t = fast_simplification.simplify(vertices.astype(np.float32), triangles.astype(np.int32),
                                        target_reduction=1.0 - max_triangles / len(triangles))
    return np.asarray(v, dtype=float), np.asarray(t, dtype=np.int64)
