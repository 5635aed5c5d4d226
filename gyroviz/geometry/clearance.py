"""How far the drawn bodies can turn before one passes through another.

The 3D view multiplies phi and theta by a factor K so that micro-radian motion can be seen.
With the device's true gap (10 um under a 740 um frame) the gimbal frame touches the
substrate at about 0.03 rad, so K is bounded by the geometry. This module finds that bound
for a set of angles, and the depth of the gap a drawing needs so that a larger K still keeps
every body apart.

The bodies are the boxes `gyroviz.geometry.meshes` builds its solids from (um): the gimbal
frame's four sides, the plate around its hole and the proof mass, the substrate slab around
and below the pit, the clamp pads and anchor posts. The torsion bars are left out: each one
twists about its own axis between the two bodies it joins, which a rigid drawing cannot
show, so in a drawing they always touch both. Two boxes overlap when no separating axis
exists among their 15 candidate axes (face normals and edge cross products), which is exact
for boxes.

Poses: gimbal Rx(K phi), plate Rx(K phi) Ry(K theta) (`gyroviz.core.kinematics`); the
substrate turn moves every body alike and does not matter. The device is symmetric under
x -> -x and y -> -y and the bodies only close in as an angle grows, so a set of angles is
clear at K when its Pareto front in (|phi|, |theta|) is: only the front is tested.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gyroviz.errors import ParameterError
from gyroviz.geometry.geometry import Geometry

#: gaps a drawing may use (um), tried in order when the true one is too shallow for K
DRAWN_GAPS_UM: tuple[float, ...] = (20.0, 50.0, 100.0, 200.0)  # 200 um: the frame clears 33 degrees
QUARTER_TURN = 0.5 * math.pi  # factors are not searched beyond a quarter turn of the largest angle
FRONT_POINTS = 128            # the Pareto front is coarsened to this many dominating corners


@dataclass(frozen=True)
class Box:
    """An axis-aligned box in its body's frame (um)."""

    name: str
    center: tuple[float, float, float]
    half: tuple[float, float, float]


def box(name: str, x0: float, x1: float, y0: float, y1: float, z0: float, z1: float) -> Box:
    """The box between two corners (um)."""
    return Box(name, (0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.5 * (z0 + z1)),
               (0.5 * abs(x1 - x0), 0.5 * abs(y1 - y0), 0.5 * abs(z1 - z0)))


def body_boxes(g: Geometry) -> dict[str, list[Box]]:
    """The boxes of each body that can collide: "frame" (gimbal), "plate", "substrate", "anchors"."""
    h = 0.5 * g.thickness
    ox, oy, ix, iy = 0.5 * g.frame_outer_x, 0.5 * g.frame_outer_y, 0.5 * g.frame_inner_x, 0.5 * g.frame_inner_y
    frame = [box("gimbal frame +y side", -ox, ox, iy, oy, -h, h), box("gimbal frame -y side", -ox, ox, -oy, -iy, -h, h),
             box("gimbal frame +x side", ix, ox, -iy, iy, -h, h), box("gimbal frame -x side", -ox, -ix, -iy, iy, -h, h)]
    px, py = 0.5 * g.plate_x, 0.5 * g.plate_y
    if g.has_proof_mass:
        mx, my, H = 0.5 * g.proof_mass_x, 0.5 * g.proof_mass_y, 0.5 * g.proof_mass_height
        plate = [box("plate", -px, px, my, py, -h, h), box("plate", -px, px, -py, -my, -h, h),
                 box("plate", mx, px, -my, my, -h, h), box("plate", -px, -mx, -my, my, -h, h),
                 box("proof mass", -mx, mx, -my, my, -H, H)]
    else:
        plate = [box("plate", -px, px, -py, py, -h, h)]
    top, bottom = g.substrate_top, g.substrate_top - g.substrate_thickness
    sx = g.pad_x0 + g.anchor_size + g.substrate_margin
    sy = 0.5 * max(g.pad_y, g.frame_outer_y) + g.substrate_margin
    if g.pit_depth > 0:
        floor, qx, qy = top - g.pit_depth, 0.5 * g.pit_x, 0.5 * g.pit_y
        substrate = [box("substrate", -sx, sx, -sy, sy, bottom, floor),
                     box("substrate", qx, sx, -sy, sy, floor, top), box("substrate", -sx, -qx, -sy, sy, floor, top),
                     box("substrate", -qx, qx, qy, sy, floor, top), box("substrate", -qx, qx, -sy, -qy, floor, top)]
    else:
        substrate = [box("substrate", -sx, sx, -sy, sy, bottom, top)]
    anchors = []
    for s in (-1.0, 1.0):
        x0, x1 = sorted((s * g.pad_x0, s * (g.pad_x0 + g.anchor_size)))
        anchors.append(box("clamp pad", x0, x1, -0.5 * g.pad_y, 0.5 * g.pad_y, -h, h))
        for yc in (-0.5 * g.anchor_spacing, 0.5 * g.anchor_spacing):
            a = 0.5 * g.anchor_size
            anchors.append(box("anchor", x0, x1, yc - a, yc + a, top, h))
    return {"frame": frame, "plate": plate, "substrate": substrate, "anchors": anchors}


def _rot_x(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)


def _rot_y(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def _overlap(ca, ra, ea, cb, rb, eb) -> np.ndarray:
    """Whether oriented boxes overlap (interiors), vectorised over leading axes.

    c: (..., 3) centres, r: (..., 3, 3) rotations (columns = box axes), e: (..., 3) half sizes.
    """
    axes_a, axes_b = np.swapaxes(ra, -1, -2), np.swapaxes(rb, -1, -2)  # rows = axes
    cross = np.cross(axes_a[..., :, None, :], axes_b[..., None, :, :]).reshape(*axes_a.shape[:-2], 9, 3)
    L = np.concatenate([axes_a, axes_b, cross], axis=-2)                # (..., 15, 3)
    d = np.abs(np.einsum("...kj,...j->...k", L, cb - ca))
    rA = np.einsum("...ki,...i->...k", np.abs(np.einsum("...kj,...ij->...ki", L, axes_a)), ea)
    rB = np.einsum("...ki,...i->...k", np.abs(np.einsum("...kj,...ij->...ki", L, axes_b)), eb)
    # a cross product of (near-)parallel axes is ~0 and separates nothing; touching is not overlap
    norm = np.linalg.norm(L, axis=-1)
    return ~np.any((d >= rA + rB - 1e-9 * norm) & (norm > 1e-9), axis=-1)


def _radial(c: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Smallest and largest distance from O of the points of each box."""
    far = np.linalg.norm(np.abs(c) + e, axis=-1)
    near = np.linalg.norm(np.maximum(np.abs(c) - e, 0.0), axis=-1)
    return near, far


def _radial_overlap(ca, ea, cb, eb) -> np.ndarray:
    """(boxes a, boxes b): whether the distance ranges from O of two boxes overlap."""
    na, fa = _radial(ca, ea)
    nb, fb = _radial(cb, eb)
    return (na[:, None] <= fb[None, :]) & (nb[None, :] <= fa[:, None])


def _arrays(boxes: list[Box]) -> tuple[np.ndarray, np.ndarray]:
    return np.array([b.center for b in boxes], float), np.array([b.half for b in boxes], float)


def contacts(geometry: Geometry, phi, theta) -> list[tuple[str, str]]:
    """The pairs of parts that overlap at angles (phi, theta) (rad, as drawn), one pose."""
    hit = _hits(body_boxes(geometry), np.atleast_1d(float(phi)), np.atleast_1d(float(theta)))
    return sorted({pair for pair, m in hit.items() if m.any()})


def _hits(boxes: dict[str, list[Box]], phi: np.ndarray, theta: np.ndarray) -> dict[tuple[str, str], np.ndarray]:
    """{(moving part, other part): overlap per pose} for poses (phi[i], theta[i])."""
    n = len(phi)
    r1 = _rot_x(phi)                       # gimbal in the substrate frame
    r2 = r1 @ _rot_y(theta)                # plate
    eye = np.broadcast_to(np.eye(3), (n, 3, 3))
    placed = {"frame": r1, "plate": r2, "substrate": eye, "anchors": eye}
    pairs = (("frame", "substrate"), ("frame", "anchors"), ("plate", "substrate"), ("plate", "frame"))
    out: dict[tuple[str, str], np.ndarray] = {}
    for a, b in pairs:
        ca, ea = _arrays(boxes[a])
        cb, eb = _arrays(boxes[b])
        # every rotation here is about an axis through O, so a point keeps its distance from O:
        # boxes whose distance ranges from O do not overlap can never touch
        near = _radial_overlap(ca, ea, cb, eb)
        if not near.any():
            continue
        ii, jj = np.nonzero(near)
        hit = _body_overlap(placed[a], ca[ii], ea[ii], placed[b], cb[jj], eb[jj])
        for col, (i, j) in enumerate(zip(ii, jj)):
            key = (boxes[a][i].name, boxes[b][j].name)
            out[key] = out.get(key, np.zeros(n, bool)) | hit[:, col]
    return out


def _body_overlap(ra, ca, ea, rb, cb, eb) -> np.ndarray:
    """(n poses, m box pairs): whether box i of body a overlaps box i of body b.

    The test of `_overlap`, arranged for boxes that turn with their body: all boxes of a body
    share its rotation, so the 15 candidate axes and the boxes' extents along them are
    computed once per pose, not once per pair.

    ra, rb: (n, 3, 3) body rotations (columns = box axes); ca, ea, cb, eb: (m, 3) box centres
    and half sizes in their bodies' frames.
    """
    axes_a, axes_b = np.swapaxes(ra, -1, -2), np.swapaxes(rb, -1, -2)  # rows = axes
    cross = np.cross(axes_a[:, :, None, :], axes_b[:, None, :, :]).reshape(len(ra), 9, 3)
    L = np.concatenate([axes_a, axes_b, cross], axis=1)                 # (n, 15, 3)
    norm = np.linalg.norm(L, axis=-1)[:, :, None]                        # (n, 15, 1)
    rA = np.abs(L @ ra) @ ea.T                                           # (n, 15, m)
    rB = np.abs(L @ rb) @ eb.T
    d = np.abs(L @ (rb @ cb.T - ra @ ca.T))                              # centre distance along each axis
    # a cross product of (near-)parallel axes is ~0 and separates nothing; touching is not overlap
    return ~np.any((d >= rA + rB - 1e-9 * norm) & (norm > 1e-9), axis=1)


PIECE = 1 << 16


def pareto_front(phi, theta, points: int = FRONT_POINTS, bins: int = 8192) -> tuple[np.ndarray, np.ndarray]:
    """Corners (|phi|, |theta|) that dominate every sample, at most `points` of them.

    The samples are binned by |phi| (`bins` bins); each bin is represented by its upper edge
    and the largest |theta| in it, which dominates the bin's samples (conservative by one bin
    width, 1/8192 of the peak |phi|). The Pareto front of those corners is coarsened to
    `points` corners, each the componentwise max of a run of consecutive front points."""
    phi, theta = np.asarray(phi, float).ravel(), np.asarray(theta, float).ravel()
    if len(phi) == 0:
        return np.zeros(0), np.zeros(0)
    top = float(max(np.abs(phi[i:i + PIECE]).max() for i in range(0, len(phi), PIECE)))
    if top > 0 and len(phi) > bins:
        best = np.full(bins, -1.0)
        for i in range(0, len(phi), PIECE):  # in pieces: a million poses need no copies of their size
            idx = np.minimum((np.abs(phi[i:i + PIECE]) * (bins / top)).astype(np.int64), bins - 1)
            np.maximum.at(best, idx, np.abs(theta[i:i + PIECE]))
        used = best >= 0
        a, b = (np.arange(1, bins + 1) * (top / bins))[used], best[used]
    else:
        a, b = np.abs(phi), np.abs(theta)
    order = np.argsort(-a, kind="stable")  # |phi| descending (a tie may keep a dominated point: harmless)
    a, b = a[order], b[order]
    best_so_far = np.maximum.accumulate(b)
    keep = np.ones(len(a), bool)
    keep[1:] = b[1:] > best_so_far[:-1]
    fa, fb = a[keep], b[keep]              # |phi| falls, |theta| rises along the front
    if len(fa) > points:
        edges = np.linspace(0, len(fa), points + 1).astype(int)
        fa = np.maximum.reduceat(fa, edges[:-1])
        fb = np.maximum.reduceat(fb, edges[:-1])
    return fa, fb


@dataclass(frozen=True)
class Clearance:
    """The largest factor a set of angles can be drawn at.

    Attributes
    ----------
    factor : float
        Largest K at which no pose (K phi, K theta) puts a body through another (inf if none
        does up to a quarter turn of the largest angle).
    binding : tuple of str
        The two parts that touch first at that factor ("" if none).
    gap_um : float
        The gap under the structure of the geometry tested.
    """

    factor: float
    binding: tuple[str, str]
    gap_um: float


def max_factor(geometry: Geometry, phi, theta, *, rtol: float = 1e-3) -> Clearance:
    """The largest exaggeration K for which no pose (K phi_i, K theta_i) makes two bodies overlap.

    Parameters
    ----------
    geometry : Geometry
        The drawn device (um).
    phi, theta : array_like
        True-scale angles (rad) of the poses to be drawn.
    rtol : float
        Relative precision of the bisection on K.
    """
    fa, fb = pareto_front(phi, theta)
    peak = float(max(fa.max(initial=0.0), fb.max(initial=0.0)))
    gap = float(geometry.gap)
    if not peak > 0:
        return Clearance(math.inf, ("", ""), gap)
    if not math.isfinite(peak):
        raise ParameterError(f"angles with peak {peak!r} are not allowed: finite numbers")
    boxes = body_boxes(geometry)

    def hits(k: float, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, tuple[str, str] | None]:
        """Which of the poses (k a, k b) put a body through another, and the first pair that does."""
        hit = _hits(boxes, k * a, k * b)
        first = next((pair for pair, m in hit.items() if m.any()), None)
        return np.any(list(hit.values()), axis=0) if hit else np.zeros(len(a), bool), first

    if hits(0.0, fa, fb)[1] is not None:
        raise ParameterError(f"geometry with gap {gap:g} um is not allowed here: its bodies overlap at rest")
    lo, hi = 0.0, QUARTER_TURN / peak
    hit, _ = hits(hi, fa, fb)
    if not hit.any():
        return Clearance(math.inf, ("", ""), gap)
    # Bisection on K = the smallest factor at which some pose hits. A pose clear at a factor
    # where another hits has its own limit above K: it is dropped, so the later steps test
    # only the poses that can still bind.
    a, b = fa[hit], fb[hit]
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        hit, _ = hits(mid, a, b)
        if hit.any():
            hi, a, b = mid, a[hit], b[hit]
        else:
            lo = mid
    return Clearance(lo, hits(hi, a, b)[1] or ("", ""), gap)


@dataclass(frozen=True)
class Drawing:
    """How to draw a run at factor K so that no body passes through another.

    Attributes
    ----------
    geometry : Geometry
        The drawn geometry: the true one, or the true one with a deeper gap.
    true_limit : Clearance
        The largest factor of the true geometry.
    limit : Clearance
        The largest factor of the drawn geometry.
    overlap : bool
        True when even the deepest drawn gap does not keep the bodies apart at K.
    """

    geometry: Geometry
    true_limit: Clearance
    limit: Clearance
    overlap: bool

    @property
    def deepened(self) -> bool:
        """Whether the gap is drawn deeper than it is."""
        return self.limit.gap_um != self.true_limit.gap_um


def drawing(geometry: Geometry, k: float, phi, theta) -> Drawing:
    """The true geometry if it clears factor `k`, else the shallowest of `DRAWN_GAPS_UM`
    that does (or the deepest, marked as overlapping, if none does)."""
    fa, fb = pareto_front(phi, theta)  # once: every trial below reuses it
    true = max_factor(geometry, fa, fb)
    if k <= true.factor:
        return Drawing(geometry, true, true, False)
    drawn = geometry
    for gap in (g for g in DRAWN_GAPS_UM if g > geometry.gap):
        drawn = geometry.replace(gap=gap)
        if not any(m.any() for m in _hits(body_boxes(drawn), k * fa, k * fb).values()):
            return Drawing(drawn, true, max_factor(drawn, fa, fb), False)
    return Drawing(drawn, true, max_factor(drawn, fa, fb), True)
