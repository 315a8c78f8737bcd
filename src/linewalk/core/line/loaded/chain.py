"""A discretised chain: the independent check of the elastic-catenary span model.

The wire between two fixed towers is cut into a few hundred straight elastic links (unstretched
length l_i, stiffness EA/l_i); the weight of each link is lumped half on each of its end nodes,
and each point load hangs on a node placed at its material position. The static shape minimises
the total potential energy

    Π = Σ_links EA/(2·l_i)·(d_i − l_i)² + Σ_nodes F_i·y_i,   d_i = |r_{i+1} − r_i|,

which is solved by Newton's method with the analytic gradient and the exact (banded) Hessian,
a backtracking line search on Π, and `scipy.linalg.solveh_banded` for each step. Nothing here
uses the closed-form elastic catenary of `elastic`: the start is a parabola through the towers.
It is slow (tens of milliseconds per shape) and meant for tests and benchmarks only.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import quad
from scipy.linalg import LinAlgError, solveh_banded

from linewalk.core.line import catenary
from linewalk.core.line.section import Span


class ChainShape(NamedTuple):
    """A solved chain; node 0 is tower A, the last node tower B."""

    material_m: NDArray[np.float64]
    """Unstretched arc length of each node from tower A [m]."""
    x_m: NDArray[np.float64]
    """Horizontal distance of each node from tower A [m]."""
    y_m: NDArray[np.float64]
    """Elevation of each node above tower A's attachment [m]."""
    horizontal_tension_n: NDArray[np.float64]
    """Horizontal component of each link's tension [N] (equal in all links at equilibrium)."""
    load_nodes: tuple[int, ...]
    """Index of the node carrying each point load, in the order given."""
    energy_gravity_j: float
    """Σ (lumped wire weight)·y over the nodes [J] (point loads not included)."""
    energy_strain_j: float
    """Σ EA/(2l)·(d − l)² over the links [J]."""

    def link_slopes_rad(self) -> NDArray[np.float64]:
        """Slope angle of each link [rad], > 0 rising toward tower B."""
        return np.arctan2(np.diff(self.y_m), np.diff(self.x_m))


def chain_nodes_m(
    unstretched_length_m: float,
    load_positions_m: Sequence[float],
    base_link_m: float = 1.0,
    fine_link_m: float = 0.02,
    fine_reach_m: float = 1.0,
) -> NDArray[np.float64]:
    """Material positions of the nodes [m]: links of about `base_link_m`, refined to
    `fine_link_m` within `fine_reach_m` of each load, with a node exactly at each load."""
    l0 = unstretched_length_m
    n = max(math.ceil(l0 / base_link_m), 2)
    nodes = set(np.linspace(0.0, l0, n + 1).tolist())
    fine = np.arange(-fine_reach_m, fine_reach_m + 0.5 * fine_link_m, fine_link_m)
    for p in load_positions_m:
        nodes.update(q for q in (p + fine).tolist() if 0.0 < q < l0)
    keep = sorted(nodes)
    pinned = {0.0, l0, *load_positions_m}
    out = [keep[0]]
    for q in keep[1:]:
        if q in pinned:
            while len(out) > 1 and q - out[-1] < 0.5 * fine_link_m and out[-1] not in pinned:
                out.pop()
            out.append(q)
        elif q - out[-1] >= 0.5 * fine_link_m:
            out.append(q)
    if out[-1] != l0:
        out[-1] = l0
    return np.array(out)


def solve_chain(
    horizontal_length_m: float,
    height_difference_m: float,
    unstretched_length_m: float,
    weight_n_per_m: float,
    axial_stiffness_n: float,
    loads: Sequence[tuple[float, float]] = (),
    base_link_m: float = 1.0,
    fine_link_m: float = 0.02,
) -> ChainShape:
    """The chain's static shape for (material position [m], load [N]) point loads.

    `weight_n_per_m` is per unstretched metre. Raises RuntimeError if Newton does not reach a
    force residual below 1e-7 of the wire's weight.
    """
    length, rise, l0, w0 = (
        horizontal_length_m,
        height_difference_m,
        unstretched_length_m,
        weight_n_per_m,
    )
    q = chain_nodes_m(l0, [p for p, _ in loads], base_link_m, fine_link_m)
    links = np.diff(q)
    node_weight = np.zeros_like(q)
    node_weight[:-1] += 0.5 * w0 * links
    node_weight[1:] += 0.5 * w0 * links
    force = node_weight.copy()
    load_nodes = []
    for p, load in loads:
        k = int(np.argmin(np.abs(q - p)))
        load_nodes.append(k)
        force[k] += load
    chain = _Chain(links, axial_stiffness_n / links, force, length, rise)
    scale = w0 * l0
    z = _newton(chain, _parabola_start(length, rise, l0, q), scale)
    r = chain.unpack(z)
    dr = np.diff(r, axis=0)
    d = np.hypot(dr[:, 0], dr[:, 1])
    tension = chain.stiffness * (d - links)
    residual = np.zeros_like(r)
    residual[:-1] -= (tension / d)[:, None] * dr
    residual[1:] += (tension / d)[:, None] * dr
    residual[:, 1] += force
    worst = float(np.max(np.abs(residual[1:-1])))
    if worst > 1e-7 * scale:
        raise RuntimeError(f"chain: force residual {worst!r} N after Newton")
    return ChainShape(
        material_m=q,
        x_m=r[:, 0],
        y_m=r[:, 1],
        horizontal_tension_n=tension * dr[:, 0] / d,
        load_nodes=tuple(load_nodes),
        energy_gravity_j=float(np.dot(node_weight, r[:, 1])),
        energy_strain_j=float(np.sum(0.5 * chain.stiffness * (d - links) ** 2)),
    )


def _parabola_start(
    length: float, rise: float, l0: float, q: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Newton's start: a parabola through the towers, 0.2 % longer than the unstretched wire,
    with the nodes spaced along it in proportion to their material positions ``q`` (every link
    in tension); the free nodes' (x, y) flattened."""
    fine_x = np.linspace(0.0, length, 4001)

    def parabola(sag_m: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        return fine_x, rise * fine_x / length - 4.0 * sag_m * fine_x * (length - fine_x) / length**2

    def arc(sag_m: float) -> NDArray[np.float64]:
        px, py = parabola(sag_m)
        return np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(px), np.diff(py)))])

    target = 1.002 * l0
    lo, hi = 0.0, length
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if arc(mid)[-1] < target else (lo, mid)
    sag = 0.5 * (lo + hi)
    px, py = parabola(sag)
    along = arc(sag)
    xs = np.interp(q / l0 * along[-1], along, px)
    ys = np.interp(q / l0 * along[-1], along, py)
    return np.column_stack([xs[1:-1], ys[1:-1]]).ravel()


@dataclass(frozen=True)
class _Chain:
    """The discretised chain: each link's unstretched length and stiffness, each node's
    vertical force, the ends at the towers; its potential energy Π, gradient and Hessian."""

    links: NDArray[np.float64]
    stiffness: NDArray[np.float64]
    force: NDArray[np.float64]
    length: float
    rise: float

    def unpack(self, zz: NDArray[np.float64]) -> NDArray[np.float64]:
        ends = (np.array([0.0, 0.0]), np.array([self.length, self.rise]))
        return np.vstack([ends[0], zz.reshape(-1, 2), ends[1]])

    def energy(self, zz: NDArray[np.float64]) -> float:
        r = self.unpack(zz)
        d = np.hypot(*np.diff(r, axis=0).T)
        return float(
            np.sum(0.5 * self.stiffness * (d - self.links) ** 2) + np.dot(self.force, r[:, 1])
        )

    def gradient(
        self, z: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """(∇Π over the free nodes, each link's length, each link's unit vector)."""
        r = self.unpack(z)
        dr = np.diff(r, axis=0)
        d = np.hypot(dr[:, 0], dr[:, 1])
        e = dr / d[:, None]
        tension = self.stiffness * (d - self.links)
        grad_nodes = np.zeros_like(r)
        grad_nodes[:-1] -= tension[:, None] * e
        grad_nodes[1:] += tension[:, None] * e
        grad_nodes[:, 1] += self.force
        return grad_nodes[1:-1].ravel(), d, e

    def hessian_banded(
        self, d: NDArray[np.float64], e: NDArray[np.float64], m: int
    ) -> NDArray[np.float64]:
        """The Hessian in upper banded storage (``ab[3 + i - j, j] = A[i, j]``). Each link's
        block is K = k·[(1 − l/d)·I + (l/d)·e·eᵀ], the first term clipped at zero to keep it
        positive semi-definite for a slack link."""
        links, stiffness = self.links, self.stiffness
        soft = np.maximum(1.0 - links / d, 0.0)
        kxx = stiffness * (soft + (links / d) * e[:, 0] ** 2)
        kyy = stiffness * (soft + (links / d) * e[:, 1] ** 2)
        kxy = stiffness * (links / d) * e[:, 0] * e[:, 1]
        ab = np.zeros((4, m))
        ab[3, 0::2] = kxx[:-1] + kxx[1:]
        ab[3, 1::2] = kyy[:-1] + kyy[1:]
        ab[2, 1::2] = kxy[:-1] + kxy[1:]  # A[2i, 2i+1]
        inner = slice(1, -1)  # links between two free nodes
        ab[1, 2::2] = -kxx[inner]  # A[2i, 2i+2]
        ab[1, 3::2] = -kyy[inner]  # A[2i+1, 2i+3]
        ab[2, 2::2] = -kxy[inner]  # A[2i+1, 2i+2]
        ab[0, 3::2] = -kxy[inner]  # A[2i, 2i+3]
        return ab


def _newton(chain: _Chain, z: NDArray[np.float64], scale: float) -> NDArray[np.float64]:
    """Newton on Π from ``z`` with a backtracking line search, to a gradient below 1e-10 of
    ``scale`` (the wire's weight) or a step below 1e-13 of the span."""
    for _iteration in range(200):
        grad, d, e = chain.gradient(z)
        if np.max(np.abs(grad)) < 1e-10 * scale:
            return z
        ab = chain.hessian_banded(d, e, len(z))
        try:
            step = -solveh_banded(ab, grad)
        except LinAlgError:
            step = -grad / np.max(np.abs(ab[3]))
        base = chain.energy(z)
        slope = float(np.dot(grad, step))
        t = 1.0
        while t > 1e-12:
            trial = z + t * step
            # (the allowance for rounding lets Newton finish where Π no longer resolves steps)
            if chain.energy(trial) <= base + 1e-4 * t * slope + 1e-12 * abs(base):
                break
            t *= 0.5
        z = z + t * step
        if np.max(np.abs(t * step)) < 1e-13 * chain.length:
            return z
    raise RuntimeError("chain: Newton did not converge in 200 iterations")


def ledger_material_m(
    span: Span, arc_m: float, weight_n_per_m: float, axial_stiffness_n: float
) -> float:
    """Unstretched length [m] of the ledger's catenary from tower A to arc length `arc_m` [m]
    at the ledger's tension H0 = c·w: ∫ ds/(1 + T0/EA), by scipy's quad over x (independent of
    the closed form the model uses)."""
    c, x0 = span.catenary_constant_m, span.vertex_x_m
    k = c * weight_n_per_m / axial_stiffness_n
    x_end = catenary.horizontal_at_arc_m(arc_m, x0, c)
    value, _ = quad(
        lambda x: math.cosh((x - x0) / c) / (1.0 + k * math.cosh((x - x0) / c)),
        0.0,
        x_end,
        epsabs=0.0,
        epsrel=1e-13,
    )
    return float(value)


def chain_for_span(
    span: Span,
    weight_n_per_m: float,
    axial_stiffness_n: float,
    loads_at_arc: Sequence[tuple[float, float]] = (),
    base_link_m: float = 1.0,
    fine_link_m: float = 0.02,
) -> tuple[ChainShape, list[float]]:
    """The chain of one ledger span: its unstretched length and each load's material position
    from `ledger_material_m`, weight per unstretched metre w·S/L0 (the ledger's wire weight).

    `loads_at_arc` are (arc length from tower A [m], load [N]); a load of 0 N only places a
    node. Returns the shape (y above tower A) and the loads' material positions [m], in the
    order given (`ChainShape.load_nodes` follows the same order).
    """
    l0 = ledger_material_m(span, span.arc_length_m, weight_n_per_m, axial_stiffness_n)
    material = [
        ledger_material_m(span, arc, weight_n_per_m, axial_stiffness_n) for arc, _ in loads_at_arc
    ]
    shape = solve_chain(
        span.horizontal_length_m,
        span.end_elevation_m - span.start_elevation_m,
        l0,
        weight_n_per_m * span.arc_length_m / l0,
        axial_stiffness_n,
        [(p, load) for p, (_, load) in zip(material, loads_at_arc, strict=True)],
        base_link_m,
        fine_link_m,
    )
    return shape, material
