"""Figures for the design report, each returned as a matplotlib figure."""

from __future__ import annotations

import numpy as np

from ..core import sources as src
from ..plots.style import AXIS_COLORS, plt


def peak_bars(peaks: dict, authority_F: float, authority_T: float):
    """Peak |force| and |torque| per source on log scales, with the thrusters' authority.

    A source whose peak is zero is written "0" at the axis's floor instead of a bar; a source
    without that quantity (a force-only or torque-only source) is written "none".
    """
    names = list(src.NAMES)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
    for ax, key, unit, auth in (
        (axes[0], "peak_force_N", "N", authority_F),
        (axes[1], "peak_torque_Nm", "N m", authority_T),
    ):
        raw = [peaks[key][n] for n in names]
        positive = [v for v in raw if v is not None and v > 0] + [auth]
        floor = 10.0 ** np.floor(np.log10(min(positive))) / 10.0
        top = 10.0 ** np.ceil(np.log10(max(positive))) * 3.0
        y = np.arange(len(names))
        vals = np.array([v if v is not None and v > 0 else np.nan for v in raw])
        ax.barh(y, vals - floor, left=floor, color="#4c72b0")
        for k, v in enumerate(raw):
            if v is None or v <= 0:
                ax.text(
                    floor * 1.3,
                    k,
                    "none" if v is None else "0",
                    va="center",
                    fontsize=8,
                    color="0.3",
                )
        ax.set_xscale("log")
        ax.set_xlim(floor, top)
        ax.set_yticks(y, [src.label(n) for n in names], fontsize=8)
        ax.axvline(
            auth, color="#c44e52", ls="--", lw=1.2, label=f"smallest authority {auth:.3g} {unit}"
        )
        ax.set_xlabel(f"peak {'force' if unit == 'N' else 'torque'} [{unit}]")
        ax.grid(True, axis="x", which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
        ax.invert_yaxis()
    return fig


def overlay(
    series: list[tuple[str, np.ndarray, np.ndarray]], ylabel: str, title: str, log: bool = False
):
    """Several labelled time histories on one axis (the page's full width)."""
    fig, ax = plt.subplots(figsize=(10, 3.4), constrained_layout=True)
    for label, t, y in series:
        if log:
            ax.semilogy(t, np.maximum(np.abs(y), 1e-18), lw=1.2, label=label)
        else:
            ax.plot(t, y, lw=1.2, label=label)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel, fontsize=9)
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def authority_envelope(
    b: np.ndarray, f_max: np.ndarray, disturbance: np.ndarray | None = None, f_min=None
):
    """Largest pure force in each direction of the x-y, x-z and y-z planes (linear programmes)."""
    from ..core.allocation import authority_signed

    fig, axes = plt.subplots(
        1, 3, figsize=(10, 4.0), constrained_layout=True, subplot_kw={"projection": "polar"}
    )
    angles = np.linspace(0, 2 * np.pi, 73)
    for ax, (i, j, name) in zip(axes, ((0, 1, "x-y"), (0, 2, "x-z"), (1, 2, "y-z")), strict=True):
        radius = []
        for a in angles:
            e = np.zeros(6)
            e[i], e[j] = np.cos(a), np.sin(a)
            # rotate the map so that the wanted direction is the first axis
            basis = np.eye(6)
            basis[0] = e
            q, _ = np.linalg.qr(basis.T)
            q[:, 0] *= np.sign(q[:, 0] @ e)
            radius.append(authority_signed(q.T @ b, f_max, f_min)[0, 0] * 1e3)
        ax.plot(angles, radius, color="#4c72b0", lw=1.5, label="authority")
        if disturbance is not None:
            d = np.hypot(disturbance[i], disturbance[j]) * 1e3
            ax.plot(
                angles,
                np.full_like(angles, d),
                "--",
                color="#c44e52",
                lw=1.0,
                label="peak disturbance",
            )
        ax.set_title(f"{name} plane, force [mN]", fontsize=9, pad=14)
        ax.tick_params(labelsize=7)
    axes[0].legend(fontsize=7, loc="lower left", bbox_to_anchor=(-0.2, -0.2))
    return fig


def saturation_demo(b: np.ndarray, f_max: np.ndarray, f_min=None, weights=None):
    """A wrench beyond the authority: what clamping, scaling and bounded least squares deliver."""
    from ..core.allocation import (
        allocate_bounded_lsq,
        allocate_pinv,
        allocate_redistribute,
        allocate_scale,
        authority,
        bounds,
    )

    lo, hi = bounds(f_max, f_min, b.shape[1])
    auth = authority(b, hi, lo)
    w = np.array([2.0 * auth[0], 0.4 * auth[1], 0.0, 0.0, 0.0, 0.3 * auth[5]])
    results = {
        "clamp each thruster": b @ np.clip(allocate_pinv(b, w), lo, hi),
        "scale the wrench": b @ allocate_scale(b, w, hi, lo),
        "redistribute": b @ allocate_redistribute(b, w, hi, lo, weights),
        "bounded least squares": b @ allocate_bounded_lsq(b, w, hi, lo, weights),
    }
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), constrained_layout=True, width_ratios=[1, 1])
    width = 0.16
    x = np.arange(3)
    for ax, part, unit, names in (
        (axes[0], slice(0, 3), "force [mN]", ["Fx", "Fy", "Fz"]),
        (axes[1], slice(3, 6), "torque [mN m]", ["Tx", "Ty", "Tz"]),
    ):
        ax.bar(x - 2.0 * width, w[part] * 1e3, width, color="0.6", label="commanded")
        for k, (name, got) in enumerate(results.items()):
            ax.bar(x + (k - 1.0) * width, got[part] * 1e3, width, label=name)
        ax.set_xticks(x, names)
        ax.set_ylabel(unit)
        ax.axhline(0, color="k", lw=0.6)
        ax.grid(True, axis="y", alpha=0.3)
    axes[1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.suptitle("Allocation of a wrench beyond the authority", fontsize=10)
    return fig


def histograms(panels: list[tuple[str, np.ndarray, float | None, str]]):
    """Histograms of sweep quantities; each panel (label, values, limit, side of the limit).

    Two panels a row, each at half the page's width. A quantity that spans more than a decade
    is binned and drawn on a log scale, so its smallest values stay visible; the minimum (and,
    for an upper limit, the maximum) is marked with its value, and the limit as a dashed line.
    """
    n = len(panels)
    rows = (n + 1) // 2
    fig, axes = plt.subplots(rows, 2, figsize=(10, 3.3 * rows), constrained_layout=True)
    axes = np.atleast_1d(axes).ravel()
    for ax in axes[n:]:
        ax.axis("off")
    for ax, (label, values, limit, side) in zip(axes, panels, strict=False):
        v = np.asarray(values, dtype=float)
        v = v[np.isfinite(v)]
        if v.size == 0:
            ax.text(0.5, 0.5, "no finite values", ha="center", transform=ax.transAxes)
            ax.set_xlabel(label)
            continue
        lo, hi = float(v.min()), float(v.max())
        log = lo > 0 and hi > 10 * lo
        nbins = min(40, max(8, v.size // 3))
        bins = np.geomspace(lo, hi, nbins + 1) if log and hi > lo else nbins
        ax.hist(v, bins=bins, color="#4c72b0")
        if log:
            ax.set_xscale("log")
        else:
            ax.ticklabel_format(axis="x", style="sci", scilimits=(-2, 4), useMathText=True)
        marks = [("min", lo, 0.96)] + ([("max", hi, 0.86)] if side == "below" else [])
        for word, x, y in marks:
            ax.axvline(x, color="k", lw=1.0)
            right = word == "max"
            ax.annotate(
                f"{word} {x:.3g}",
                (x, y),
                xycoords=("data", "axes fraction"),
                xytext=(-3 if right else 3, 0),
                textcoords="offset points",
                fontsize=8,
                va="top",
                ha="right" if right else "left",
            )
        if limit is not None:
            near = _limit_in_view(lo, hi, limit, log)
            text = f"limit {limit:.3g} ({side})"
            if near:
                ax.axvline(limit, color="#c44e52", ls="--", lw=1.4, label=text)
                ax.legend(fontsize=8, loc="upper right")
            else:
                arrow = "->" if limit > hi else "<-"
                where = 0.98 if limit > hi else 0.02
                ax.text(
                    where,
                    0.5,
                    f"{text}\n{arrow} off this scale",
                    transform=ax.transAxes,
                    ha="right" if limit > hi else "left",
                    color="#c44e52",
                    fontsize=8,
                )
        ax.set_xlabel(label)
        ax.set_ylabel("runs")
        ax.grid(True, which="both", alpha=0.3)
    return fig


def _limit_in_view(lo: float, hi: float, limit: float, log: bool) -> bool:
    """Whether a limit is drawn on the data's scale: within three spans of the data (three
    decades on a log scale); a limit further off is named at the edge instead."""
    if log:
        span = np.log10(hi / lo) if hi > lo else 1.0
        return limit > 0 and abs(np.log10(limit) - np.log10(np.clip(limit, lo, hi))) <= 3 * span
    span = hi - lo if hi > lo else max(abs(hi), 1e-300)
    return abs(limit - np.clip(limit, lo, hi)) <= 3 * span


def comparison_bars(
    rows: list[tuple[str, list[float]]],
    labels: list[str],
    ylabel: str,
    title: str,
    log: bool = True,
    references: list[float] | None = None,
    reference_label: str = "smallest force authority",
):
    """Grouped bars of one quantity for several cases (e.g. two presets).

    ``references`` (one per case) are drawn as dashed lines in the case's colour, for example
    each design's authority. On a log scale the axis starts seven decades below the largest value;
    a zero sits on the axis and is labelled "0".
    """
    fig, ax = plt.subplots(figsize=(8, 3.4), constrained_layout=True)
    x = np.arange(len(labels))
    width = 0.8 / max(1, len(rows))
    top = max([max(v) for _, v in rows] + list(references or []) + [1e-30])
    floor = top * 1e-7 if log else 0.0
    for k, (name, vals) in enumerate(rows):
        vals = np.asarray(vals, dtype=float)
        pos = x + (k - (len(rows) - 1) / 2) * width
        bars = ax.bar(pos, np.maximum(vals, floor), width, label=name)
        colour = bars.patches[0].get_facecolor()
        if log:
            for xp, v in zip(pos, vals, strict=True):
                if v < floor:
                    ax.text(xp, floor, "0" if v == 0 else "<", ha="center", va="bottom", fontsize=7)
        if references is not None:
            ax.axhline(references[k], color=colour, ls="--", lw=1.0)
    if log:
        ax.set_yscale("log")
        ax.set_ylim(floor, top * 3.0)
    ax.set_xticks(x, labels, fontsize=8, rotation=30, ha="right")
    ax.set_ylabel(ylabel)
    title = title + (f"; dashed: {reference_label}" if references is not None else "")
    ax.set_title(title, fontsize=9)
    ax.grid(True, axis="y", which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    return fig


def air_field_slice(field, box_min_C, box_max_C, paths, t: float = 0.0, n: int = 121):
    """Speed of the cabin air field on the planes z = 0 and y = 0 of C through home, at time t.

    Parameters
    ----------
    field : :class:`middeck.core.airfield.AirFieldParams` (the run's loaded block).
    box_min_C, box_max_C : (3,) [m] the cabin box, drawn and used (grown by 10 %) as the extent.
    paths : list of (label, (T, 3) [m] CM positions in C) drawn on both planes.
    t : [s] run time of the slice.
    n : samples along the longest side.
    """
    from ..core.airfield import air_velocity_C
    from ..plots.cabin import draw_box

    lo, hi = np.asarray(box_min_C, dtype=float), np.asarray(box_max_C, dtype=float)
    pad = 0.1 * (hi - lo)
    lo, hi = lo - pad, hi + pad
    h = float(np.max(hi - lo)) / (n - 1)
    fig, axes = plt.subplots(2, 1, figsize=(9, 5.6), constrained_layout=True)
    for ax, (a, b) in zip(axes, ((0, 1), (0, 2)), strict=True):
        ua = np.linspace(lo[a], hi[a], max(2, round((hi[a] - lo[a]) / h) + 1))
        ub = np.linspace(lo[b], hi[b], max(2, round((hi[b] - lo[b]) / h) + 1))
        pts = np.zeros((ub.size, ua.size, 3))
        pts[..., a], pts[..., b] = np.meshgrid(ua, ub)
        u, _ = air_velocity_C(pts, t, field)
        mesh = ax.pcolormesh(ua, ub, np.linalg.norm(u, axis=-1), cmap="viridis", shading="auto")
        k = max(1, ua.size // 24)
        ax.quiver(
            ua[::k], ub[::k], u[::k, ::k, a], u[::k, ::k, b], color="w", alpha=0.7, width=0.002
        )
        draw_box(ax, box_min_C, box_max_C, a, b, ec="0.9")
        for label, r in paths:
            r = np.asarray(r, dtype=float)
            ax.plot(r[:, a], r[:, b], color="#ff7f0e", lw=1.5, label=label)
        ax.plot(0.0, 0.0, "+", color="r", ms=10, label="home")
        ax.set_aspect("equal")
        ax.set_xlabel(f"{'xyz'[a]} in C [m]")
        ax.set_ylabel(f"{'xyz'[b]} in C [m]")
        ax.set_title(f"{'xyz'[3 - a - b]} = 0 through home, t = {t:g} s", fontsize=9)
        fig.colorbar(mesh, ax=ax, label="air speed [m/s]", shrink=0.9)
    axes[0].legend(fontsize=7, loc="upper right")
    return fig


__all__ = [
    "AXIS_COLORS",
    "air_field_slice",
    "authority_envelope",
    "comparison_bars",
    "histograms",
    "overlay",
    "peak_bars",
    "saturation_demo",
]


def wheel_hold(ds, capacity_Nms, no_dump=None):
    """The reaction wheels over a hold: speed against its limit, momentum against the capacity
    (and, dashed, the same hold without momentum management), and the dumping torque with the
    dumping periods shaded.

    ds : a run Dataset with ``wheel_speed``, ``wheel_momentum``, ``dumping_torque`` and the
    ``wheel`` coordinate; capacity_Nms : (3,) [N m s] per D axis; no_dump : the same run with
    ``wheels.management.form = "off"``, or None.
    """
    import json

    from ..plots.style import escape_text

    t = ds.time.values
    summary = json.loads(ds.attrs["summary_json"])["wheels"]
    limit = np.asarray(summary["speed_limit_rad_s"])
    fig, axes = plt.subplots(3, 1, figsize=(10, 7.5), sharex=True, constrained_layout=True)
    ax = axes[0]
    along = [int(np.argmax(np.abs(a))) for a in summary["axes_D"]]
    same = len(set(along)) == len(along)  # one wheel per D axis: colour it as the axis
    for i, name in enumerate(ds.wheel.values):
        color = AXIS_COLORS["xyz"[along[i]]] if same else None
        ax.plot(t, 100 * ds.wheel_speed.values[:, i] / limit[i], lw=1.1, color=color,
                label=escape_text(name))  # fmt: skip
        if no_dump is not None:
            ax.plot(t, 100 * no_dump.wheel_speed.values[:, i] / limit[i], lw=0.9, ls="--",
                    color=ax.lines[-1].get_color())  # fmt: skip
    for s in (-100, 100):
        ax.axhline(s, color="#c44e52", ls=":", lw=1.2)
    ax.set_ylabel("speed / limit [%]")
    ax.set_title(
        "Reaction wheels over the hold" + (" (dashed: without dumping)" if no_dump else ""),
        fontsize=10,
    )
    ax.legend(fontsize=8, ncol=3)
    ax = axes[1]
    for j, a in enumerate("xyz"):
        ax.plot(t, 1e3 * ds.wheel_momentum.values[:, j], color=AXIS_COLORS[a], lw=1.1, label=a)
        if no_dump is not None:
            ax.plot(t, 1e3 * no_dump.wheel_momentum.values[:, j], color=AXIS_COLORS[a], lw=0.9,
                    ls="--")  # fmt: skip
    top = 1e3 * float(np.max(capacity_Nms))
    for s in (-top, top):
        ax.axhline(s, color="#c44e52", ls=":", lw=1.2)
    ax.set_ylabel("wheel momentum h [mN m s], D")
    ax.legend(fontsize=8, ncol=3, title=f"capacity {top:.3g} mN m s (dotted)", title_fontsize=8)
    ax = axes[2]
    dump = ds.dumping_torque.values
    for j, a in enumerate("xyz"):
        ax.plot(t, 1e3 * dump[:, j], color=AXIS_COLORS[a], lw=1.1, label=a)
    on = np.any(dump != 0.0, axis=-1)
    if on.any():
        ax.fill_between(t, 0, 1, where=on, transform=ax.get_xaxis_transform(), color="0.85",
                        step="post", label="dumping")  # fmt: skip
    ax.set_ylabel("dumping torque [mN m], D")
    ax.set_xlabel("time [s]")
    ax.legend(fontsize=8, ncol=4)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return fig
