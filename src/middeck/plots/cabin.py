"""Where things are: the cabin box, home, the jets, the free-flyer and its path.

:func:`cabin_scene` collects the geometry of a scenario once (everything in the cabin frame C,
metres, origin at the home point), and two renderers draw it: :func:`cabin_figure` as a top (x-y)
or side (x-z) matplotlib view (``figures/cabin_top.png``, ``figures/cabin_side.png`` of ``run``
and ``survey``), and :func:`middeck.reporting.cabin3d.cabin_3d` as the report's interactive 3-D
view.

The width drawn for a jet where it reaches the free-flyer is ``2 sigma_u``, twice the standard
deviation of its Gaussian velocity profile at the axial distance of the free-flyer's disc centre
(``sigma_u = max(y, a D) / (2 a)``, :func:`middeck.core.airjets.velocity_sigma`): the jet speed
there is ``exp(-2) = 14 %`` of its centreline value.

Assumptions and limitations
---------------------------
* The free-flyer is drawn at home in its release attitude (D aligned with C), as its geometry
  enters the jet model; its outline is its ``envelope_m`` box about the geometric centre.
* Thruster arrows point along each thruster's positive force (``direction_D``); a T-nozzle also
  pushes the other way.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core.airjets import velocity_sigma
from ..core.constants import CM
from ..io.atomic import save_figure
from .style import escape_text, plt

VIEWS = {"top": (0, 1), "side": (0, 2)}
"""View name -> the two C axes it shows (top: x-y, side: x-z)."""

JET_WIDTH_SIGMAS = 2.0
"""Half-width of a drawn jet, in standard deviations of its velocity profile."""

PATH_COLOURS = ("#d62728", "#9467bd", "#ff7f0e", "#17becf", "#8c564b")


@dataclass(frozen=True)
class JetGeometry:
    """One cabin jet as drawn.

    origin, axis : (3,) [m] nozzle centre and unit direction, in C.
    reach_m : [m] axial distance from the nozzle to the free-flyer's disc centre at home (<= 0:
        the free-flyer is behind the nozzle).
    half_width_m : [m] ``2 sigma_u`` at that distance.
    miss_m : [m] distance of the disc centre from the jet axis.
    """

    name: str
    kind: str  # "fan" (switchable) or "jet" (always on: a diffuser or a vent)
    on: bool
    origin: np.ndarray
    axis: np.ndarray
    diameter_m: float
    exit_speed_m_s: float
    reach_m: float
    half_width_m: float
    miss_m: float

    @property
    def reach_point(self) -> np.ndarray:
        """[m] the point of the axis abreast of the free-flyer (the nozzle when behind)."""
        return self.origin + max(self.reach_m, 0.0) * self.axis


@dataclass(frozen=True)
class ThrusterGeometry:
    name: str
    kind: str
    position: np.ndarray  # (3,) [m] in C, with the free-flyer at home
    direction: np.ndarray  # (3,) unit, positive force


@dataclass(frozen=True)
class CabinScene:
    """Everything the cabin views draw, in C [m]."""

    name: str
    flyer: str
    box_min: np.ndarray
    box_max: np.ndarray
    flyer_centre: np.ndarray
    envelope_m: np.ndarray
    radius_m: float
    ventilation_m_s: np.ndarray
    jets: list[JetGeometry] = field(default_factory=list)
    thrusters: list[ThrusterGeometry] = field(default_factory=list)

    @property
    def arrow_m(self) -> float:
        """[m] the length of a thruster arrow: half the free-flyer's largest size."""
        return 0.5 * float(np.max(self.envelope_m))

    def extent(self, paths=()) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) [m] of everything drawn: the box, the jets, the free-flyer and the paths."""
        pts = [self.box_min, self.box_max]
        for j in self.jets:
            pts += [j.origin, j.reach_point]
        pts += [self.flyer_centre - self.envelope_m / 2, self.flyer_centre + self.envelope_m / 2]
        for p in paths:
            r = np.asarray(p[1], dtype=float).reshape(-1, 3)
            r = r[np.all(np.isfinite(r), axis=1)]
            if r.size:
                pts += [r.min(axis=0), r.max(axis=0)]
        pts = np.array(pts)
        return pts.min(axis=0), pts.max(axis=0)


def cabin_scene(scenario) -> CabinScene:
    """The geometry of a scenario's cabin, jets and free-flyer (module notes)."""
    ff = scenario.freeflyer
    centre = -np.asarray(ff.cm_offset_D_m, dtype=float)
    cfg = scenario.disturbances.air_jets
    on = set(cfg.fans_on) if cfg.enabled else set()
    jets = []
    for kind, items in (("fan", cfg.fans), ("jet", cfg.extra_jets)):
        for j in items:
            origin = j.position_m + scenario.anchor_offset_C_m()
            axis = np.asarray(j.direction_C, dtype=float)
            rel = centre - origin
            y = float(rel @ axis)
            miss = float(np.linalg.norm(rel - y * axis))
            sigma = float(velocity_sigma(max(y, 0.0), j.diameter_m, cfg.turbulence_factor))
            jets.append(
                JetGeometry(
                    name=j.name,
                    kind=kind,
                    on=cfg.enabled and (kind == "jet" or j.name in on),
                    origin=origin,
                    axis=axis,
                    diameter_m=j.diameter_m,
                    exit_speed_m_s=j.exit_speed_m_s,
                    reach_m=y,
                    half_width_m=JET_WIDTH_SIGMAS * sigma,
                    miss_m=miss,
                )
            )
    thrusters = [
        ThrusterGeometry(
            name=u.name,
            kind=u.kind,
            position=centre + np.asarray(u.position_D_cm, dtype=float) * CM,
            direction=np.asarray(u.direction_D, dtype=float),
        )
        for u in scenario.thrusters.units
    ]
    return CabinScene(
        name=scenario.name,
        flyer=ff.name,
        box_min=scenario.box_C_m()[0],
        box_max=scenario.box_C_m()[1],
        flyer_centre=centre,
        envelope_m=np.asarray(ff.envelope_m, dtype=float),
        radius_m=ff.radius_m,
        ventilation_m_s=np.asarray(scenario.cabin.ventilation_C_m_s, dtype=float),
        jets=jets,
        thrusters=thrusters,
    )


def circle(centre, normal, radius, n: int = 48) -> np.ndarray:
    """(n, 3) points of a circle in 3-D: ``centre``, unit ``normal``, ``radius``."""
    normal = np.asarray(normal, dtype=float)
    helper = np.eye(3)[int(np.argmin(np.abs(normal)))]
    u = np.cross(normal, helper)
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    a = np.linspace(0.0, 2.0 * np.pi, n)
    return np.asarray(centre) + radius * (np.cos(a)[:, None] * u + np.sin(a)[:, None] * v)


def jet_outline(jet: JetGeometry, n: int = 48) -> tuple[np.ndarray, np.ndarray]:
    """The nozzle circle and the circle of half-width ``2 sigma_u`` where the jet reaches the
    free-flyer, each (n, 3)."""
    return (
        circle(jet.origin, jet.axis, jet.diameter_m / 2, n),
        circle(jet.reach_point, jet.axis, jet.half_width_m, n),
    )


def path_label(label: str, r) -> str:
    """``label`` with the path's largest distance from home, for legends."""
    r = np.asarray(r, dtype=float).reshape(-1, 3)
    d = np.linalg.norm(r[np.all(np.isfinite(r), axis=1)], axis=1)
    if d.size == 0:
        return label
    far = float(d.max())
    text = f"{far * 1e3:.3g} mm" if far < 1.0 else f"{far:.3g} m"
    return f"{label} (at most {text} from home)"


def _hull(points2d: np.ndarray) -> np.ndarray:
    """The convex hull of 2-D points, as a closed polygon (Andrew's monotone chain)."""
    pts = sorted({(round(float(x), 12), round(float(y), 12)) for x, y in points2d})
    if len(pts) < 3:
        return np.array(pts)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def draw_box(ax, box_min_C, box_max_C, a: int, b: int, **style) -> None:
    """The cabin box (``box_min_C`` to ``box_max_C`` [m]) on the plane of C's axes a and b, as a
    dashed outline (``style`` passes on to matplotlib's Rectangle)."""
    from matplotlib.patches import Rectangle

    lo, hi = box_min_C, box_max_C
    kw = {"fill": False, "ls": "--", "lw": 1.0, **style}
    ax.add_patch(Rectangle((lo[a], lo[b]), hi[a] - lo[a], hi[b] - lo[b], **kw))


def draw_view(ax, scene: CabinScene, view: str = "top", paths=None) -> None:
    """Draw one view of ``scene`` on ``ax``; ``paths`` is a list of ``(label, r_C)`` or
    ``(label, r_C, t_s)`` with ``r_C`` (T, 3) [m] positions of the free-flyer's CM in C."""
    from matplotlib.patches import Polygon, Rectangle

    i, j = VIEWS[view]
    names = "xyz"
    lo, hi = scene.box_min, scene.box_max
    draw_box(ax, lo, hi, i, j, ec="0.35", label="cabin box (the CM stays inside)")
    # jets: a cone from the nozzle to the 2-sigma circle where they reach the free-flyer
    jet_labelled = False
    labelled: set[str] = set()
    names_at: dict[tuple[float, float], list[tuple[str, bool]]] = {}
    for jet in scene.jets:
        o = jet.origin
        colour = "#1f77b4" if jet.kind == "fan" else "#2ca02c"
        if not jet.on:
            ax.plot(o[i], o[j], "s", ms=5, mfc="none", mec="0.6", zorder=3)
            names_at.setdefault((round(o[i], 3), round(o[j], 3)), []).append((jet.name, False))
            continue
        nozzle, reach = jet_outline(jet)
        if jet.reach_m > 0:
            hull = _hull(np.concatenate([nozzle, reach])[:, [i, j]])
            label = None
            if not jet_labelled:
                label = f"jet to {JET_WIDTH_SIGMAS:g} sigma at the free-flyer"
                jet_labelled = True
            ax.add_patch(Polygon(hull, closed=True, fc=colour, ec="none", alpha=0.12, label=label))
            r = jet.reach_point
            ax.plot([o[i], r[i]], [o[j], r[j]], color=colour, lw=0.8, alpha=0.8)
            ax.plot(reach[:, i], reach[:, j], color=colour, lw=0.8, alpha=0.7)
        kind = "fan on" if jet.kind == "fan" else "vent or diffuser"
        ax.plot(
            o[i],
            o[j],
            "s" if jet.kind == "fan" else "D",
            ms=5,
            color=colour,
            zorder=3,
            label=None if kind in labelled else kind,
        )
        labelled.add(kind)
        names_at.setdefault((round(o[i], 3), round(o[j], 3)), []).append((jet.name, True))
    for (x, y), items in names_at.items():
        on_here = any(on for _, on in items)
        ax.annotate(
            escape_text(", ".join(n for n, _ in items)),
            (x, y),
            fontsize=6,
            color="#1f4e79" if on_here else "0.55",
            xytext=(3, 3),
            textcoords="offset points",
        )
    # ventilation: one arrow from the box's lower corner
    v = scene.ventilation_m_s
    if np.linalg.norm(v[[i, j]]) > 0:
        span = 0.25 * float(np.min(hi[[i, j]] - lo[[i, j]]))
        d = v[[i, j]] / np.linalg.norm(v[[i, j]])
        start = np.array([lo[i], lo[j]]) + 0.12 * (hi[[i, j]] - lo[[i, j]])
        ax.annotate(
            "",
            xy=tuple(start + span * d),
            xytext=tuple(start),
            arrowprops={"arrowstyle": "-|>", "color": "#17becf", "lw": 2.0},
        )
        ax.plot([], [], color="#17becf", lw=2.0, label=f"ventilation {np.linalg.norm(v):.3g} m/s")
    # the free-flyer: its envelope, its thrusters and home
    c, e = scene.flyer_centre, scene.envelope_m
    ax.add_patch(
        Rectangle(
            (c[i] - e[i] / 2, c[j] - e[j] / 2),
            e[i],
            e[j],
            fc="#ffdd99",
            ec="#b8860b",
            lw=1.0,
            alpha=0.6,
            zorder=2,
            label=escape_text(f"{scene.flyer} at home"),
        )
    )
    if scene.thrusters:
        p = np.array([t.position for t in scene.thrusters])
        d = np.array([t.direction for t in scene.thrusters]) * scene.arrow_m
        ax.quiver(
            p[:, i],
            p[:, j],
            d[:, i],
            d[:, j],
            angles="xy",
            scale_units="xy",
            scale=1.0,
            width=0.004,
            color="#8b4513",
            zorder=4,
            label="thrusters (positive force)",
        )
    ax.plot(0.0, 0.0, "+", color="k", ms=10, mew=1.5, zorder=5, label="home")
    for k, p in enumerate(paths or []):
        label, r = p[0], np.asarray(p[1], dtype=float).reshape(-1, 3)
        colour = PATH_COLOURS[k % len(PATH_COLOURS)]
        ax.plot(
            r[:, i],
            r[:, j],
            color=colour,
            lw=1.3,
            zorder=6,
            label=escape_text(path_label(label, r)),
        )
        ax.plot(r[-1:, i], r[-1:, j], "o", color=colour, ms=3, zorder=6)
    plo, phi = scene.extent(paths or [])
    pad = 0.08 * float(np.max(phi - plo))
    ax.update_datalim([(plo[i] - pad, plo[j] - pad), (phi[i] + pad, phi[j] + pad)])
    ax.margins(0.0)
    ax.autoscale_view()
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(f"{names[i]} in C [m]")
    ax.set_ylabel(f"{names[j]} in C [m]")
    ax.grid(True, alpha=0.25)


def cabin_figure(scenario_or_scene, view: str = "top", paths=None, title: str | None = None):
    """One view of the cabin (``"top"``: x-y, ``"side"``: x-z) as a matplotlib figure.

    ``paths`` : optional list of ``(label, r_C)`` or ``(label, r_C, t_s)``, the free-flyer's CM
    positions (T, 3) [m] in C, drawn over the scene (the hold, a step, a worst case).
    """
    scene = (
        scenario_or_scene
        if isinstance(scenario_or_scene, CabinScene)
        else cabin_scene(scenario_or_scene)
    )
    i, j = VIEWS[view]
    lo, hi = scene.extent(paths or [])
    ratio = float((hi[j] - lo[j]) / max(hi[i] - lo[i], 1e-9))
    ax_w = min(8.0, 6.0 / ratio) if ratio > 0.75 else 8.0
    ax_h = ax_w * ratio + 0.6
    fig, (ax, key) = plt.subplots(
        2,
        1,
        figsize=(max(ax_w, 6.5), ax_h + 1.0),
        height_ratios=[ax_h, 0.8],
        constrained_layout=True,
    )
    draw_view(ax, scene, view, paths)
    key.axis("off")
    key.legend(*ax.get_legend_handles_labels(), fontsize=7, loc="center", ncol=3, frameon=False)
    what = "top view (x-y)" if view == "top" else "side view (x-z)"
    ax.set_title(title or escape_text(f"{scene.name}: cabin, {what}"), fontsize=10)
    return fig


def dataset_path(ds, label: str):
    """``(label, r_C, t_s)`` from a run or survey Dataset's ``position``."""
    return (label, np.asarray(ds.position.values), np.asarray(ds.time.values))


def write_cabin_figures(scenario, folder: str | Path, paths=None) -> list[Path]:
    """``folder/cabin_top.png`` and ``folder/cabin_side.png``; returns their paths."""
    folder = Path(folder)
    scene = cabin_scene(scenario)
    out = []
    for view in VIEWS:
        p = folder / f"cabin_{view}.png"
        save_figure(p, cabin_figure(scene, view, paths))
        out.append(p)
    return out
