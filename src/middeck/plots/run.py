"""Closed-loop figures in the style of the thesis's chapter 5 (figures 5.13, 5.16-5.19)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core.constants import CM
from ..io.atomic import save_figure
from .style import AXIS_COLORS, escape_text, plt, tidy_signal_axis


def thruster_curve_figure(scenario):
    """The scenario's thrust curve: the T-nozzle figure, or one curve per single-nozzle size."""
    from .. import params

    fc = scenario.thrusters.force_curve
    curve = params.force_curve(fc)
    units = scenario.thrusters.units
    if all(u.kind == "t_nozzle" for u in units):
        return force_curve_figure(
            curve,
            np.asarray(fc.valve_position_cm),
            curve.force_a_N,
            label=f"table ({escape_text(fc.source)})",
        )
    fig, ax = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
    x = np.linspace(0.0, curve.travel, 301)
    fa, _ = curve.nozzle_forces(x)
    rho = params.density_ratio(scenario)
    for size in sorted({u.force_scale for u in units if u.kind == "single"}, reverse=True):
        names = [u.name for u in units if u.kind == "single" and u.force_scale == size]
        shown = escape_text(", ".join(names) if len(names) <= 4 else f"{len(names)} nozzles")
        line = ax.plot(x / CM, fa * size * rho * 1e3, lw=1.4, label=f"{shown}")[0]
        ax.plot(
            fc.valve_position_cm,
            curve.force_a_N * size * rho * 1e3,
            "o",
            ms=4,
            color=line.get_color(),
        )
    ax.set_xlabel("valve position [cm] (closed at the full travel)")
    ax.set_ylabel("thrust [mN]")
    ax.set_title(
        f"Single nozzles: thrust against valve position\n{escape_text(fc.source)}", fontsize=9
    )
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def force_curve_figure(curve, measured_cm=None, measured_N=None, title=None, label=None):
    """Thrust against valve position with the measured points (thesis Figure 5.13)."""
    fig, ax = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
    x = np.linspace(0.0, curve.travel, 301)
    fa, fb = curve.nozzle_forces(x)
    ax.plot(x / CM, fa * 1e3, color="#1f77b4", label="nozzle A (PCHIP)")
    ax.plot(x / CM, fb * 1e3, color="#ff7f0e", label="nozzle B (mirror)")
    ax.plot(x / CM, (fa - fb) * 1e3, color="k", lw=1.6, label="net thrust")
    if measured_cm is not None:
        ax.plot(
            measured_cm,
            np.asarray(measured_N) * 1e3,
            "o",
            color="#1f77b4",
            ms=5,
            label=label or "measured (Table D.10)",
        )
    fit = curve.fit()
    ax.plot(
        x / CM,
        (fit["intercept_N"] + fit["slope_N_per_m"] * x) * 1e3,
        ":",
        color="0.4",
        label=f"linear fit, {fit['slope_N_per_cm'] * 1e3:.2f} mN/cm",
    )
    ax.axhline(0, color="0.6", lw=0.6)
    ax.axvline(curve.travel / 2 / CM, color="0.6", lw=0.6, ls="--")
    ax.set_xlabel("valve position [cm]")
    ax.set_ylabel("force [mN]")
    ax.set_title(title or f"Thrust against valve position (full on {curve.full_on * 1e3:.2f} mN)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def step_figure(runs, labels, axis="x", title=None, limit_s=None):
    """Position, velocity and acceleration along one axis for step responses (Figs 5.16, 5.17)."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True, constrained_layout=True)
    for ds, label in zip(runs, labels, strict=True):
        t = ds.time.values
        x = ds.position.sel(axis=axis).values
        v = ds.velocity.sel(axis=axis).values
        a = np.gradient(v, t)
        axes[0].plot(t, x, lw=1.3, label=label)
        axes[1].plot(t, v, lw=1.0)
        axes[2].plot(t, a, lw=0.8)
    ref = runs[-1].reference.sel(axis=axis).values
    axes[0].plot(runs[-1].time.values, ref, "--", color="0.5", lw=0.8, label="reference")
    if limit_s is not None:
        for ax in axes:
            ax.axvline(limit_s, color="#d62728", ls=":", lw=1.0)
        axes[0].text(
            limit_s,
            axes[0].get_ylim()[0],
            " bang-bang limit",
            color="#d62728",
            fontsize=8,
            va="bottom",
        )
    t_end = float(runs[-1].time.values[-1])
    if limit_s is not None and 6.0 * limit_s < 0.5 * t_end:
        axes[0].set_xlim(0.0, max(30.0, 6.0 * limit_s))  # a quick move: show the move itself
    axes[0].set_ylabel(f"{axis} [m]")
    axes[1].set_ylabel(f"v{axis} [m/s]")
    axes[2].set_ylabel(f"a{axis} [m/s^2]")
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(title or f"Step response along {axis}", fontsize=11)
    return fig


def disturbance_figure(ds, axis="x", title=None):
    """Disturbance input and the bus's response along one axis (thesis Figure 5.18)."""
    fig, axes = plt.subplots(4, 1, figsize=(8, 8), sharex=True, constrained_layout=True)
    t = ds.time.values
    i = "xyz".index(axis)
    axes[0].plot(t, ds.force_total.values[:, i] * 1e3, color="k", lw=1.0)
    axes[0].set_ylabel(f"disturbance F{axis} [mN]")
    axes[1].plot(t, ds.force_command.values[:, i] * 1e3, color="#1f77b4", lw=0.8)
    axes[1].set_ylabel(f"command F{axis} [mN]")
    axes[2].plot(t, ds.velocity.values[:, i] * 1e3, color="#2ca02c", lw=0.8)
    axes[2].set_ylabel(f"v{axis} [mm/s]")
    axes[3].plot(
        t, (ds.position.values[:, i] - ds.reference.values[:, i]) * 1e3, color="#d62728", lw=0.8
    )
    axes[3].set_ylabel(f"{axis} error [mm]")
    axes[3].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.suptitle(title or "Disturbance response", fontsize=11)
    return fig


def hold_figure(ds, title=None):
    """Six channels holding station (thesis Figure 5.19): position and attitude errors."""
    fig, axes = plt.subplots(3, 2, figsize=(10, 7.5), sharex=True, constrained_layout=True)
    t = ds.time.values
    err = ds.position.values - ds.reference.values
    att = ds.attitude.values
    for i, c in enumerate("xyz"):
        axes[i, 0].plot(t, err[:, i] * 1e3, color=AXIS_COLORS[c], lw=0.8)
        tidy_signal_axis(axes[i, 0], err[:, i] * 1e3)
        axes[i, 0].set_ylabel(f"{c} error [mm]")
        axes[i, 1].plot(t, np.degrees(att[:, i]), color=AXIS_COLORS[c], lw=0.8)
        tidy_signal_axis(axes[i, 1], np.degrees(att[:, i]))
        axes[i, 1].set_ylabel(f"rotation {c} [deg]")
        for ax in axes[i]:
            ax.grid(True, alpha=0.3)
    for ax in axes[2]:
        ax.set_xlabel("time [s]")
    fig.suptitle(title or "Six-channel hold", fontsize=11)
    return fig


def write_run_figures(ds, scenario, folder: str | Path, companion=None) -> list[Path]:
    """The run's figure set; ``companion`` is an extra (label, Dataset) for the step figure.

    Among them the cabin views ``cabin_top.png`` and ``cabin_side.png`` with the run's path.
    """
    from .. import params
    from ..sim.requirements import bang_bang_time
    from .cabin import dataset_path, write_cabin_figures

    folder = Path(folder)
    step = ds.attrs.get("step") or ""
    paths = write_cabin_figures(
        scenario, folder, [dataset_path(ds, f"step {step}" if step else "hold")]
    )
    paths.append(folder / "thrust_vs_valve.png")
    save_figure(paths[-1], thruster_curve_figure(scenario))
    if step:
        axis = step.split("=")[0].split(",")[0]
        runs, labels = [ds], ["with PID (this run)"]
        if companion is not None:
            runs, labels = [companion[1], ds], [companion[0], "with PID (this run)"]
        dist = abs(float(step.split("=")[1].split(",")[0]))
        limit = bang_bang_time(
            dist, params.axis_authority(scenario)["xyz".index(axis)], scenario.freeflyer.mass_kg
        )
        paths.append(folder / "step_response.png")
        save_figure(paths[-1], step_figure(runs, labels, axis, limit_s=limit))
    paths.append(folder / "disturbance_response.png")
    save_figure(paths[-1], disturbance_figure(ds))
    paths.append(folder / "six_channel_hold.png")
    save_figure(paths[-1], hold_figure(ds))
    return paths
