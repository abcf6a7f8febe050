"""A guiding path's geometry tabulated on a uniform arc-length grid, for batch simulation.

``GuidePath.sample`` and ``project`` evaluate the analytic curve (a sine's every point costs
a sin and a cos per vehicle and Newton iteration). A batch of vehicles that only ever needs
the geometry at arc lengths it already knows closely (the simulator's RK stages and the
projection warm-started from the integrated s) can instead interpolate a table: position,
unit tangent, curvature c, curvature rate g and tangent angle at nodes ``spacing_m`` apart,
one cubic Hermite piece per cell for each (the derivatives are the geometry's own: r' = t,
t' = c n, c' = g, angle' = c, and g' by a one-sided difference inside the cell), written as
power-basis coefficients so that a lookup is one gather and three multiply-adds per
quantity, with no transcendental function. The angle is continuous within each cell (a path
that reports it wrapped to (-pi, pi] is unwrapped cell by cell), so lookups in two cells may
differ by a multiple of 2 pi.

Accuracy is checked, not assumed: at set-up every cell is compared with the analytic path
at five interior points (where a Hermite piece's error peaks) and the spacing halved until
every quantity is within its tolerance (``POSITION_TOLERANCE_M`` ...). Hermite's error falls
16x per halving on a smooth curve; a curve whose higher derivatives jump inside cells (a
waypoint spline's knots) may need more than ``MAX_CELLS`` cells, and then has no table
(``path_table`` returns None and the caller evaluates the path itself).

Open paths are tabulated at least ``MARGIN_M`` beyond both ends, along their straight extensions
(curvature 0 there; cells never straddle an end, where the curvature may jump, so within
rounding of an end node a lookup may take either side's c and g); arc lengths outside the
table are reported as such. Closed paths are tabulated over one lap
and looked up modulo the length.
"""

from __future__ import annotations

import dataclasses
import math
import weakref
from typing import Any

import numpy as np
import numpy.typing as npt

from epc_ros.core.geometry.path_geometry import GuidePath

__all__ = [
    "PathTable",
    "path_table",
    "POSITION_TOLERANCE_M",
    "TANGENT_TOLERANCE",
    "CURVATURE_TOLERANCE_PER_M",
    "CURVATURE_RATE_TOLERANCE_PER_M2",
    "TANGENT_ANGLE_TOLERANCE_RAD",
    "MAX_CELLS",
    "MARGIN_M",
]

FloatArray = npt.NDArray[np.float64]

#: Largest error of the tabulated position against the analytic path (m), checked.
POSITION_TOLERANCE_M = 1e-10
#: Largest error of each tabulated unit-tangent component (dimensionless), checked.
TANGENT_TOLERANCE = 1e-10
#: Largest error of the tabulated curvature (1/m), checked.
CURVATURE_TOLERANCE_PER_M = 1e-9
#: Largest error of the tabulated curvature rate (1/m^2), checked.
CURVATURE_RATE_TOLERANCE_PER_M2 = 1e-8
#: Largest error of the tabulated tangent angle (rad, to a multiple of 2 pi), checked.
TANGENT_ANGLE_TOLERANCE_RAD = 1e-10
#: Most cells a table may have (28 floats each: 224 B; 2^16 cells = 14.7 MB).
MAX_CELLS = 1 << 16
#: How far beyond each end of an open path the table runs at least (m), along its extensions.
MARGIN_M = 4.0

_FIRST_SPACING_M = 0.05
_CHECK_FRACTIONS = np.array([0.125, 0.25, 0.5, 0.75, 0.875])
_DIFFERENCE_STEP_FRACTION = 1e-3  # g' by a one-sided difference over this fraction of a cell
_TOLERANCES = np.array([POSITION_TOLERANCE_M, POSITION_TOLERANCE_M, TANGENT_TOLERANCE,
                        TANGENT_TOLERANCE, CURVATURE_TOLERANCE_PER_M,
                        CURVATURE_RATE_TOLERANCE_PER_M2, TANGENT_ANGLE_TOLERANCE_RAD])
QUANTITIES = ("x_m", "y_m", "tangent_x", "tangent_y", "curvature_per_m",
              "curvature_rate_per_m2", "tangent_rad")
"""The tabulated quantities, in the order of a lookup's columns."""


@dataclasses.dataclass(frozen=True, slots=True, eq=False)
class PathTable:
    """One path's geometry as cubic pieces on a uniform arc-length grid.

    Attributes:
        start_m: arc length of the first node (m; -MARGIN_M on an open path, 0 closed).
        spacing_m: node spacing (m).
        cells: number of cells.
        closed: s is looked up modulo ``length_m``.
        length_m: the path's length (one lap) (m).
        coefficients: (7, 4, cells): per quantity (``QUANTITIES``) and power of the cell's
            fraction t in [0, 1] the cubics' power-basis coefficients, one contiguous row
            per quantity and power (a lookup of one quantity gathers from four rows).
        by_power: the same numbers as (4, 7, cells), each power's rows for every quantity
            together (a lookup of every quantity gathers four (7, N) blocks).
        by_cell: the same numbers as (cells, 7, 4), each cell's 28 together (what a loop
            over vehicles reads: one cell's lookup touches four cache lines).
        max_error: the largest error found at set-up per quantity, against the path.
        node_s_m, node_xy_m: the nodes' arc lengths (m) and positions (m), (cells + 1, 2).
    """

    start_m: float
    spacing_m: float
    cells: int
    closed: bool
    length_m: float
    coefficients: FloatArray
    by_power: FloatArray
    by_cell: FloatArray
    max_error: tuple[float, ...]
    node_s_m: FloatArray
    node_xy_m: FloatArray
    _tree: list[Any] = dataclasses.field(default_factory=list, repr=False)

    def nearest_nodes(self, x_m: FloatArray, y_m: FloatArray, count: int) -> FloatArray:
        """The arc lengths of the ``count`` table nodes nearest each point (N, count),
        nearest first: starting points for a projection that has no hint."""
        if not self._tree:
            from scipy.spatial import cKDTree  # deferred, as the path's own global search

            self._tree.append(cKDTree(self.node_xy_m))
        _, index = self._tree[0].query(np.stack([x_m, y_m], axis=-1), k=count)
        nearest: FloatArray = self.node_s_m[np.asarray(index).reshape(len(x_m), count)]
        return nearest

    def cells_of(self, s_m: FloatArray) -> tuple[npt.NDArray[np.intp], FloatArray,
                                                  npt.NDArray[np.bool_] | None]:
        """The cell holding each arc length in ``s_m`` (shape (N,)) and the fraction t in
        [0, 1) across it; and a mask of the entries outside the table (None when there are
        none: closed paths never have any). Entries outside get the nearest end cell (and a
        t beyond [0, 1]), so what they are given is an extrapolation: replace it."""
        position = s_m - self.start_m
        position *= 1.0 / self.spacing_m
        if self.closed:
            position -= self.cells * np.floor(position * (1.0 / self.cells))
        cell = position.astype(np.intp)
        outside = None
        if self.closed:
            np.clip(cell, 0, self.cells - 1, out=cell)  # floor's rounding at the lap's end
        else:
            beyond = (position < 0.0) | (position >= self.cells)
            if beyond.any():
                outside = beyond
                np.clip(cell, 0, self.cells - 1, out=cell)
        position -= cell
        return cell, position, outside

    def value(self, quantity: int, cell: npt.NDArray[np.intp], t: FloatArray) -> FloatArray:
        """One tabulated quantity (its index in ``QUANTITIES``) at cells and fractions from
        :meth:`cells_of`: one gather per coefficient and Horner's rule."""
        c0, c1, c2, c3 = self.coefficients[quantity]
        result: FloatArray = c3.take(cell, mode="clip")
        result *= t
        result += c2.take(cell, mode="clip")
        result *= t
        result += c1.take(cell, mode="clip")
        result *= t
        result += c0.take(cell, mode="clip")
        return result

    def values(self, cell: npt.NDArray[np.intp], t: FloatArray) -> FloatArray:
        """Every tabulated quantity at cells and fractions from :meth:`cells_of`, as (7, N)
        in ``QUANTITIES`` order: four gathers of (7, N) blocks and Horner's rule on them
        (fewer numpy calls than seven :meth:`value` calls, the same numbers)."""
        c0, c1, c2, c3 = self.by_power
        result: FloatArray = c3.take(cell, axis=1, mode="clip")
        result *= t
        result += c2.take(cell, axis=1, mode="clip")
        result *= t
        result += c1.take(cell, axis=1, mode="clip")
        result *= t
        result += c0.take(cell, axis=1, mode="clip")
        return result

    def lookup(self, s_m: FloatArray) -> tuple[FloatArray, npt.NDArray[np.bool_] | None]:
        """Every tabulated quantity at arc lengths ``s_m`` (shape (N,)).

        Returns:
            (values of shape (7, N), rows in ``QUANTITIES`` order; the mask of entries
            outside the table, or None, as :meth:`cells_of`).
        """
        cell, t, outside = self.cells_of(s_m)
        return self.values(cell, t), outside


def _node_values(path: GuidePath, s: FloatArray) -> FloatArray:
    """(7, len(s)): the analytic quantities at arc lengths s (the angle as the path gives it)."""
    sample = path.sample(s)
    tangent = np.asarray(sample.tangent_rad, dtype=float)
    return np.stack([np.asarray(sample.x_m, dtype=float), np.asarray(sample.y_m, dtype=float),
                     np.cos(tangent), np.sin(tangent),
                     np.asarray(sample.curvature_per_m, dtype=float),
                     np.asarray(sample.curvature_rate_per_m2, dtype=float), tangent])


def _wrapped(angle_rad: FloatArray) -> FloatArray:
    """Angles to [-pi, pi] (to the nearest multiple of 2 pi)."""
    wrapped: FloatArray = angle_rad - (2.0 * math.pi) * np.rint(angle_rad / (2.0 * math.pi))
    return wrapped


def _derivatives(values: FloatArray, rate_slope: FloatArray) -> FloatArray:
    """d/ds of the quantities: r' = t, t' = c n (n the left normal), c' = g, g' given,
    angle' = c."""
    _, _, tx, ty, c, g, _ = values
    return np.stack([tx, ty, -c * ty, c * tx, g, rate_slope, c])


def _build(path: GuidePath, cell_count: int,
           margin_cells: int) -> tuple[PathTable, FloatArray]:
    """A table of ``cell_count`` cells over the path (plus margins), and its nodes."""
    length = float(path.length_m)
    spacing = length / cell_count
    closed = bool(path.is_closed)
    inner = length * np.arange(cell_count + 1) / cell_count
    inner[-1] = length
    if closed or margin_cells == 0:
        nodes = inner
        start = 0.0
    else:
        before = -spacing * np.arange(margin_cells, 0, -1)
        after = length + spacing * np.arange(1, margin_cells + 1)
        nodes = np.concatenate([before, inner, after])
        start = -margin_cells * spacing
    low, high = nodes[:-1], nodes[1:]
    step = _DIFFERENCE_STEP_FRACTION * spacing
    # Each cell's ends are evaluated from inside the cell (so an open path's end cells see
    # the extension's c = g = 0, the curve's cells the curve's), and g' by second-order
    # one-sided differences that stay inside it.
    left = _node_values(path, low)
    right = _node_values(path, high)
    left_g = _node_values(path, np.concatenate([low + step, low + 2.0 * step]))[5]
    right_g = _node_values(path, np.concatenate([high - step, high - 2.0 * step]))[5]
    cells = len(low)
    left_slope = (-3.0 * left[5] + 4.0 * left_g[:cells] - left_g[cells:]) / (2.0 * step)
    right_slope = (3.0 * right[5] - 4.0 * right_g[:cells] + right_g[cells:]) / (2.0 * step)
    if not closed:
        for values, ends in ((left, low), (right, high)):
            extension = (ends < 0.0) | (ends > length)
            # A cell touching an end from outside: the extension's curvature there.
            touching = ((ends == 0.0) & (high <= 0.0)) | ((ends == length) & (low >= length))
            values[4:6, extension | touching] = 0.0
        left_slope[(high <= 0.0) | (low >= length)] = 0.0
        right_slope[(high <= 0.0) | (low >= length)] = 0.0
    # Each cell's angle continuous from its left end (the path may wrap it between the ends).
    right[6] = left[6] + _wrapped(right[6] - left[6])
    widths = high - low
    m0 = _derivatives(left, left_slope) * widths
    m1 = _derivatives(right, right_slope) * widths
    delta = right - left
    coefficients = np.stack([left, m0, 3.0 * delta - 2.0 * m0 - m1, m0 + m1 - 2.0 * delta])
    table = PathTable(start_m=start, spacing_m=spacing, cells=cells, closed=closed,
                      length_m=length,
                      coefficients=np.ascontiguousarray(coefficients.transpose(1, 0, 2)),
                      by_power=np.ascontiguousarray(coefficients),
                      by_cell=np.ascontiguousarray(coefficients.transpose(2, 1, 0)),
                      max_error=(), node_s_m=nodes,
                      node_xy_m=np.stack([np.concatenate([left[0], right[0][-1:]]),
                                          np.concatenate([left[1], right[1][-1:]])], axis=1))
    return table, nodes


def _check(path: GuidePath, table: PathTable, nodes: FloatArray) -> FloatArray:
    """The largest error per quantity at five interior points of every cell."""
    points = (nodes[:-1, None] + np.diff(nodes)[:, None] * _CHECK_FRACTIONS).reshape(-1)
    values, _ = table.lookup(points.copy())
    difference = values - _node_values(path, points)
    difference[6] = _wrapped(difference[6])
    error: FloatArray = np.max(np.abs(difference), axis=1)
    return error


def tabulate(path: GuidePath) -> PathTable | None:
    """Tabulate ``path`` (a GuidePath) to the module's tolerances, or None where more than
    MAX_CELLS cells would be needed (or the path has zero length)."""
    length = float(path.length_m)
    if not (length > 0.0 and math.isfinite(length)):
        return None
    cell_count = max(1, math.ceil(length / _FIRST_SPACING_M))
    while True:
        spacing = length / cell_count
        margin_cells = 0 if path.is_closed else math.ceil(MARGIN_M / spacing) + 1
        if cell_count + 2 * margin_cells > MAX_CELLS:
            return None
        table, nodes = _build(path, cell_count, margin_cells)
        error = _check(path, table, nodes)
        if np.all(error <= _TOLERANCES):
            return dataclasses.replace(table, max_error=tuple(float(e) for e in error))
        cell_count *= 2


_TABLES: weakref.WeakKeyDictionary[GuidePath, PathTable | None] = weakref.WeakKeyDictionary()


def path_table(path: GuidePath) -> PathTable | None:
    """``tabulate(path)``, built once per path (paths equal by spec share one table)."""
    try:
        return _TABLES[path]
    except KeyError:
        table = _TABLES[path] = tabulate(path)
        return table
