"""Polynomial muscle–tendon length and moment-arm approximation
(docs/formulation.md, "Muscle–tendon geometry").

For a muscle crossing ``n <= 4`` coordinates with polynomial order ``p`` the basis is every
monomial ``prod_i z_i**e_i`` with ``e_i >= 0`` and ``sum e_i <= p``, in nested-loop order
(``e1 = 0..p``, ``e2 = 0..p-e1``, ``e3 = 0..p-e1-e2``, ``e4 = ...``; the first crossed
coordinate is the outermost loop). There are ``C(p+n, n)`` coefficients.

Basis change. ``z_i = (q_i - center_i) / scale_i`` with ``center`` (rad) and ``scale`` (rad)
one pair per *coordinate* of a :class:`MusclePolynomials`, shared by all its muscles so that
every monomial is computed once. The reference polynomials of predictcpgait use
``center = 0``, ``scale = 1`` (``z = q`` in rad, the exact basis of
docs/formulation.md, "Muscle–tendon geometry"). Fitted polynomials
use the mid-range and half-range of the sampled coordinate ranges, so ``z`` lies in
``[-1, 1]`` and the least-squares problem stays well conditioned up to order 9. Since the
polynomial in ``z`` is again a polynomial of order ``p`` in ``q``, the model class is the same.

Evaluation::

    lMT(q)  = sum_j c_j phi_j(z)                           (m)
    MA_i(q) = -d lMT / d q_i = -(1/scale_i) d lMT / d z_i   (m; zero for non-crossed q_i)
    vMT     = -sum_i MA_i(q) * qd_i                         (m/s)
"""
from __future__ import annotations

from dataclasses import dataclass, field
from math import comb
from typing import Iterable, Sequence

import casadi as ca
import numpy as np

from .. import paths
from ..errors import DataError

MAX_DOFS = 4


def monomial_exponents(n_dofs: int, order: int) -> np.ndarray:
    """Exponents of the basis (docs/formulation.md, "Muscle–tendon geometry"), shape
    ``(C(order+n_dofs, n_dofs), n_dofs)``, nested-loop order.

    The first column is the outermost loop. ``n_dofs`` must be 1..4 (missing DOFs of the
    original 4-DOF code are padded with zero exponents, i.e. simply absent here).
    """
    if not 1 <= n_dofs <= MAX_DOFS:
        raise ValueError(f"a polynomial spans 1..{MAX_DOFS} coordinates, got {n_dofs}")
    if order < 0:
        raise ValueError(f"order must be >= 0, got {order}")
    rows: list[tuple[int, ...]] = []

    def rec(prefix: tuple[int, ...], left: int):
        if len(prefix) == n_dofs:
            rows.append(prefix)
            return
        for e in range(left + 1):
            rec(prefix + (e,), left - e)

    rec((), order)
    out = np.array(rows, dtype=int).reshape(-1, n_dofs)
    assert out.shape[0] == comb(order + n_dofs, n_dofs)
    return out


@dataclass
class MusclePolynomial:
    """One muscle's polynomial.

    Attributes:
        name: muscle name (e.g. ``'rectus_fem_r'``).
        coordinates: the crossed coordinate names, in basis order (1..4 of them).
        order: polynomial order ``p``.
        coefficients: ``C(p+n, n)`` coefficients (m) in the basis of the module docstring.
        lmt_rms: reported length RMSE of the fit (m), if known.
        ma_rms: reported moment-arm RMSE per crossed coordinate (m), if known.
    """

    name: str
    coordinates: tuple[str, ...]
    order: int
    coefficients: np.ndarray
    lmt_rms: float | None = None
    ma_rms: tuple[float, ...] | None = None

    def __post_init__(self):
        self.coordinates = tuple(self.coordinates)
        self.coefficients = np.asarray(self.coefficients, dtype=float).ravel()
        n = len(self.coordinates)
        if not 1 <= n <= MAX_DOFS:
            raise ValueError(f"muscle {self.name}: crosses {n} coordinates, must be 1..{MAX_DOFS}")
        expected = comb(self.order + n, n)
        if self.coefficients.size != expected:
            raise ValueError(f"muscle {self.name}: order {self.order} over {n} coordinates needs "
                             f"{expected} coefficients, got {self.coefficients.size}")

    @property
    def exponents(self) -> np.ndarray:
        return monomial_exponents(len(self.coordinates), self.order)


@dataclass
class MusclePolynomials:
    """Polynomials of a set of muscles over a common list of coordinates (e.g. one leg).

    Attributes:
        coordinates: the K coordinate names; the order of ``q``, ``qd`` and of MA columns.
        muscles: the M muscle polynomials; the order of lMT, vMT and MA rows.
        center, scale: basis change per coordinate (rad), see the module docstring.
    """

    coordinates: tuple[str, ...]
    muscles: list[MusclePolynomial]
    center: np.ndarray | None = None
    scale: np.ndarray | None = None
    _fn: ca.Function | None = field(default=None, init=False, repr=False, compare=False)
    _mats: tuple | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self):
        self.coordinates = tuple(self.coordinates)
        k = len(self.coordinates)
        if len(set(self.coordinates)) != k:
            raise ValueError(f"duplicate coordinates in {self.coordinates}")
        self.center = np.zeros(k) if self.center is None else np.asarray(self.center, float).ravel()
        self.scale = np.ones(k) if self.scale is None else np.asarray(self.scale, float).ravel()
        if self.center.size != k or self.scale.size != k or np.any(self.scale <= 0):
            raise ValueError("center and scale need one entry per coordinate, scale > 0")
        names = [m.name for m in self.muscles]
        if len(set(names)) != len(names):
            raise ValueError("duplicate muscle names")
        for m in self.muscles:
            missing = [c for c in m.coordinates if c not in self.coordinates]
            if missing:
                raise ValueError(f"muscle {m.name} crosses {missing}, not in {self.coordinates}")

    # ------------------------------------------------------------------ structure
    @property
    def muscle_names(self) -> list[str]:
        return [m.name for m in self.muscles]

    def __len__(self) -> int:
        return len(self.muscles)

    def __getitem__(self, name: str) -> MusclePolynomial:
        for m in self.muscles:
            if m.name == name:
                return m
        raise KeyError(name)

    def crossing_matrix(self) -> np.ndarray:
        """Boolean (M, K): muscle m crosses coordinate k."""
        out = np.zeros((len(self.muscles), len(self.coordinates)), dtype=bool)
        for i, m in enumerate(self.muscles):
            for c in m.coordinates:
                out[i, self.coordinates.index(c)] = True
        return out

    def subset(self, muscles: Iterable[str]) -> "MusclePolynomials":
        """The polynomials of the named muscles (in the given order), same coordinates."""
        return MusclePolynomials(self.coordinates, [self[n] for n in muscles], self.center, self.scale)

    @staticmethod
    def combine(parts: Sequence["MusclePolynomials"]) -> "MusclePolynomials":
        """Concatenate (e.g. left then right leg). Shared coordinates must use the same basis."""
        coords: list[str] = []
        center: list[float] = []
        scale: list[float] = []
        muscles: list[MusclePolynomial] = []
        for p in parts:
            for c, c0, s in zip(p.coordinates, p.center, p.scale):
                if c in coords:
                    j = coords.index(c)
                    if center[j] != c0 or scale[j] != s:
                        raise ValueError(f"coordinate {c} has different basis scalings in the parts")
                else:
                    coords.append(c)
                    center.append(c0)
                    scale.append(s)
            muscles.extend(p.muscles)
        return MusclePolynomials(tuple(coords), muscles, np.array(center), np.array(scale))

    # ------------------------------------------------------------------ linear maps
    def _matrices(self):
        """Unique monomials and the sparse maps onto lMT and MA (built once, cached).

        Returns ``(mono, L, D)``: ``mono`` (T, K) int exponents of the unique monomials of ``z``
        over all coordinates; ``L`` (M, T) with ``lMT = L @ phi(z)``; ``D`` list of K (M, T)
        with ``MA[:, k] = D[k] @ phi(z)`` (the -1/scale factor included).
        """
        if self._mats is not None:
            return self._mats
        k = len(self.coordinates)
        index: dict[tuple[int, ...], int] = {}

        def idx(e: tuple[int, ...]) -> int:
            if e not in index:
                index[e] = len(index)
            return index[e]

        l_ent: list[tuple[int, int, float]] = []
        d_ent: list[list[tuple[int, int, float]]] = [[] for _ in range(k)]
        for mi, m in enumerate(self.muscles):
            cols = [self.coordinates.index(c) for c in m.coordinates]
            for c, e_loc in zip(m.coefficients, m.exponents):
                e = [0] * k
                for col, ei in zip(cols, e_loc):
                    e[col] = int(ei)
                l_ent.append((mi, idx(tuple(e)), c))
                for col in cols:
                    if e[col] > 0:
                        de = list(e)
                        de[col] -= 1
                        d_ent[col].append((mi, idx(tuple(de)), -c * e[col] / self.scale[col]))
        t = len(index)
        mono = np.zeros((t, k), dtype=int)
        for e, j in index.items():
            mono[j] = e

        def dense(ent):
            a = np.zeros((len(self.muscles), t))
            for r, cidx, v in ent:
                a[r, cidx] += v
            return a

        self._mats = (mono, dense(l_ent), [dense(e) for e in d_ent])
        return self._mats

    # ------------------------------------------------------------------ numpy evaluation
    def evaluate(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Numerical evaluation at S poses.

        Args:
            q: (S, K) or (K,) coordinate values (rad), columns in ``self.coordinates`` order.
        Returns:
            lMT (S, M) in m and MA (S, M, K) in m (without a leading S axis for 1-D input).
        """
        q = np.asarray(q, dtype=float)
        single = q.ndim == 1
        q2 = np.atleast_2d(q)
        if q2.shape[1] != len(self.coordinates):
            raise ValueError(f"q has {q2.shape[1]} columns, expected {len(self.coordinates)}")
        mono, lmat, dmats = self._matrices()
        z = (q2 - self.center) / self.scale
        pmax = int(mono.max()) if mono.size else 0
        powers = z[:, :, None] ** np.arange(pmax + 1)[None, None, :]  # (S, K, pmax+1)
        phi = np.ones((q2.shape[0], mono.shape[0]))
        for kk in range(mono.shape[1]):
            phi *= powers[:, kk, mono[:, kk]]
        lmt = phi @ lmat.T
        ma = np.stack([phi @ d.T for d in dmats], axis=-1)
        return (lmt[0], ma[0]) if single else (lmt, ma)

    # ------------------------------------------------------------------ CasADi
    def casadi_function(self, name: str = "muscle_geometry") -> ca.Function:
        """``casadi.Function`` name(q[K], qd[K]) -> (lMT[M], vMT[M], MA[M×K]).

        Inputs: ``q`` coordinate values (rad) and ``qd`` their rates (rad/s), both in the order
        of :attr:`coordinates`. Outputs: ``lMT`` (m), ``vMT = -MA @ qd`` (m/s) and ``MA``
        (m; zero where a muscle does not cross), rows in :attr:`muscle_names` order. Built from
        SX with every distinct monomial computed once; cached per instance (per ``name``).
        """
        if self._fn is not None and self._fn.name() == name:
            return self._fn
        mono, lmat, dmats = self._matrices()
        k = len(self.coordinates)
        q = ca.SX.sym("q", k)
        qd = ca.SX.sym("qd", k)
        z = [(q[i] - float(self.center[i])) / float(self.scale[i]) if (self.center[i] != 0 or self.scale[i] != 1)
             else q[i] for i in range(k)]
        pmax = int(mono.max()) if mono.size else 0
        pw = [[ca.SX(1)] for _ in range(k)]
        for i in range(k):
            for _ in range(pmax):
                pw[i].append(pw[i][-1] * z[i])
        # monomials sorted by total degree so that each is one product with an earlier one
        cache: dict[tuple[int, ...], ca.SX] = {tuple([0] * k): ca.SX(1)}

        def mono_expr(e: tuple[int, ...]) -> ca.SX:
            if e in cache:
                return cache[e]
            nz = [i for i, ei in enumerate(e) if ei > 0]
            i = nz[-1]
            rest = list(e)
            rest[i] = 0
            expr = pw[i][e[i]] if len(nz) == 1 else mono_expr(tuple(rest)) * pw[i][e[i]]
            cache[e] = expr
            return expr

        phi = ca.vertcat(*[mono_expr(tuple(int(x) for x in row)) for row in mono])
        lmt = ca.mtimes(ca.DM(ca.sparsify(ca.DM(lmat))), phi)
        ma_cols = [ca.mtimes(ca.DM(ca.sparsify(ca.DM(d))), phi) for d in dmats]
        ma = ca.horzcat(*ma_cols) if ma_cols else ca.SX(len(self.muscles), 0)
        vmt = -ca.mtimes(ma, qd)
        self._fn = ca.Function(name, [q, qd], [lmt, vmt, ma], ["q", "qd"], ["lMT", "vMT", "MA"])
        return self._fn

    def lmt_vmt_moment_arms(self, q, qd):
        """lMT (M,) m, vMT (M,) m/s, MA (M×K) m at one pose; q (rad), qd (rad/s) of length K.

        ``q``/``qd`` may be CasADi SX/MX or numbers (then DM results). For many mesh points use
        ``casadi_function().map(N)``.
        """
        return tuple(self.casadi_function()(q, qd))


# ------------------------------------- reference data (docs/formulation.md, "Muscle–tendon geometry")
#: Columns of ``muscle_spanning_joint_INFO_subject1_{l,r}.mat`` as coordinate-name templates.
REFERENCE_DOFS = ("hip_flex_{s}", "hip_add_{s}", "hip_rot_{s}", "knee_flex_{s}", "ankle_flex_{s}",
                  "subt_angle_{s}")


def _mat_field(file, struct, name, field_name):
    try:
        return struct[field_name]
    except (KeyError, ValueError, IndexError):
        raise DataError(file, f"muscle '{name}' has no field '{field_name}'", field=field_name) from None


def _scalar_str(file, v, fld) -> str:
    a = np.asarray(v).ravel()
    if a.size != 1:
        raise DataError(file, f"expected one string, got {a.size} entries", field=fld)
    x = a[0]
    if isinstance(x, np.ndarray):
        x = x.ravel()[0] if x.size else ""
    return str(x)


def load_reference_polynomials(side: str, root=None, coordinate_map: dict[str, str] | None = None,
                               check_crossing: bool = True) -> MusclePolynomials:
    """Load predictcpgait's ``Polynomials/MuscleInfo_subject1_<side>.mat``
    (docs/formulation.md, "Muscle–tendon geometry").

    Args:
        side: ``'l'`` or ``'r'``.
        root: data root or predictcpgait clone (see :func:`predgait.paths.predictcpgait_root`).
        coordinate_map: optional renaming of the file's DOF names (``hip_flex_l`` ...) to the
            coordinate names of another model.
        check_crossing: also load ``muscle_spanning_joint_INFO_subject1_<side>.mat`` and require
            each muscle's DOF list to equal its row of the 43×6 crossing matrix.
    Returns:
        :class:`MusclePolynomials` over the 6 leg coordinates (hip flex, hip add, hip rot, knee,
        ankle, subtalar; rad) with the 43 muscles of docs/formulation.md, "Coordinates and muscles",
        ``center = 0``, ``scale = 1``.
    Raises:
        DataError naming the file and field when the file is missing or malformed.
    """
    import scipy.io as sio

    if side not in ("l", "r"):
        raise ValueError(f"side must be 'l' or 'r', got {side!r}")
    folder = paths.predictcpgait_root(root) / "OpenSimModel" / "subject1" / "Polynomials"
    file = folder / f"MuscleInfo_subject1_{side}.mat"
    top = f"MuscleInfo_{side}"
    if not file.is_file():
        raise DataError(file, "file not found", field=top)
    try:
        data = sio.loadmat(str(file))
    except Exception as exc:  # scipy raises several types for corrupt files
        raise DataError(file, f"cannot read MAT file: {exc}", field=top) from None
    if top not in data:
        raise DataError(file, f"variable '{top}' not found", field=top)
    try:
        arr = data[top]["muscle"][0, 0]
    except (ValueError, IndexError, KeyError):
        raise DataError(file, "expected a struct with field 'muscle'", field=f"{top}.muscle") from None
    entries = arr.ravel()
    cmap = coordinate_map or {}
    coords = tuple(cmap.get(t.format(s=side), t.format(s=side)) for t in REFERENCE_DOFS)
    muscles: list[MusclePolynomial] = []
    for i, e in enumerate(entries):
        fld = f"{top}.muscle({i + 1})"
        if isinstance(e, np.ndarray) and e.size == 1:  # a cell array of 1×1 structs
            e = e.ravel()[0]
        if getattr(e, "dtype", None) is None or e.dtype.names is None:
            raise DataError(file, "expected a struct", field=fld)
        name = _scalar_str(file, _mat_field(file, e, i + 1, "m_name"), fld + ".m_name")
        dofs_raw = np.asarray(_mat_field(file, e, name, "DOF")).ravel()
        dofs = tuple(cmap.get(d, d) for d in (_scalar_str(file, d, fld + ".DOF") for d in dofs_raw))
        unknown = [d for d in dofs if d not in coords]
        if unknown:
            raise DataError(file, f"muscle {name}: DOF {unknown} not among {coords}", field=fld + ".DOF")
        try:
            order = int(np.asarray(_mat_field(file, e, name, "order")).ravel()[0])
            coeff = np.asarray(_mat_field(file, e, name, "coeff"), dtype=float).ravel()
            lrms = float(np.asarray(_mat_field(file, e, name, "lMT_error_rms")).ravel()[0])
            marms = tuple(float(x) for x in np.asarray(_mat_field(file, e, name, "dm_error_rms")).ravel())
        except (IndexError, TypeError, ValueError) as exc:
            raise DataError(file, f"muscle {name}: malformed numeric field ({exc})", field=fld) from None
        if not np.all(np.isfinite(coeff)):
            raise DataError(file, f"muscle {name}: non-finite coefficients", field=fld + ".coeff")
        try:
            muscles.append(MusclePolynomial(name, dofs, order, coeff, lrms, marms))
        except ValueError as exc:
            raise DataError(file, str(exc), field=fld + ".coeff") from None
    if len(muscles) == 0:
        raise DataError(file, "no muscles", field=f"{top}.muscle")
    out = MusclePolynomials(coords, muscles)
    if check_crossing:
        cfile = folder / f"muscle_spanning_joint_INFO_subject1_{side}.mat"
        cvar = f"muscle_spanning_joint_INFO_{side}"
        if not cfile.is_file():
            raise DataError(cfile, "file not found", field=cvar)
        cdata = sio.loadmat(str(cfile))
        if cvar not in cdata:
            raise DataError(cfile, f"variable '{cvar}' not found", field=cvar)
        cm = np.asarray(cdata[cvar])
        if cm.shape != (len(muscles), len(REFERENCE_DOFS)):
            raise DataError(cfile, f"expected shape ({len(muscles)}, 6), got {cm.shape}", field=cvar)
        mine = out.crossing_matrix()
        bad = [muscles[i].name for i in range(len(muscles)) if not np.array_equal(mine[i], cm[i] != 0)]
        if bad:
            raise DataError(cfile, f"crossing rows disagree with the DOF lists of {bad}", field=cvar)
    return out
