"""``middeck report``: one self-contained HTML page that answers "does it keep station?".

The page runs the survey, the hold and step manoeuvres and the model-sensitivity cases, and shows,
in this order: the verdict on each requirement (MODEL.md section 16), the cabin (top, side and an
interactive 3-D view), the disturbance environment and its per-axis budget, the model
sensitivity, the actuators, the control, and the provenance. Figures are inline PNG (base64) and
the 3-D view's plotly.js is inlined once, so the page needs no network and no other file.
"""

from __future__ import annotations

import base64
import datetime as _dt
import io
import json
import math
import sys
from pathlib import Path

import numpy as np

from .._version import __version__
from ..core import sources as src
from ..core.allocation import residual_weights


def _png(fig) -> str:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode("ascii")


class _Steps:
    """Progress over the report's long steps: a bar on a terminal, silent otherwise."""

    def __init__(self, names: list[str], quiet: bool):
        from tqdm import tqdm

        self.bar = tqdm(
            total=len(names),
            disable=quiet or not sys.stderr.isatty(),
            unit="step",
            desc="report",
            file=sys.stderr,
        )
        if not self.bar.disable:
            from ..warmup import compiled_ahead

            self.bar.set_postfix_str("survey" if compiled_ahead() else FIRST_STEP_NOTE)

    def __call__(self, what: str):
        self.bar.set_postfix_str(what)
        self.bar.update(1)

    def close(self):
        self.bar.close()


STEPS = [
    "survey",
    "hold",
    "step",
    "thesis drive",
    "envelope",
    "sensitivity: jets",
    "sensitivity: atmosphere",
    "sensitivity: cabin pressure",
    "sensitivity: ventilation",
    "thesis comparison",
    "figures",
]

FIRST_STEP_NOTE = "survey (a first run after an install compiles the kernels, one to two minutes)"
"""What the progress bar says before its first step: numba compiles the kernels then."""


def _envelope_row(r) -> dict:
    """One row of the envelope verdict (a :class:`~middeck.verification.RequirementResult`)."""
    from ..sim.requirements import format_value

    c = r.check()
    if r.where:
        where = [r.where]
    else:
        where = [f"{k} = {json.dumps(v)}" for k, v in r.point.items()] or ["the nominal case"]
        if r.seed is not None:
            where.append(f"seed {r.seed}")
        if r.step:
            where.append("step " + ", ".join(f"{a} = {d:g} m" for a, d in r.step.items()))
    return {
        "name": r.name,
        "value": c.value_text(),
        "limit": c.limit_text(),
        "ok": c.ok,
        "note": "" if r.gating else "design target",
        "nominal": format_value(r.nominal, r.unit),
        "where": where,
        "rerun": "middeck run ... " + " ".join(r.rerun()),
    }


def _sweep_in_verdict(rows, path):
    """The envelope's rows with a sweep's worse runs in their place; and the store's name if any
    row changed. The sweep's minimum margins, maximum errors and speeds, and runaway count."""
    import dataclasses

    from ..sweep.summary import load

    ds, _ = load(path)
    done = (np.asarray(ds.done.values) > 0) & (np.asarray(ds.status.values) == 0)
    if not done.any():
        return rows, None
    params = ds.params.values if "params" in ds else None
    columns = {}
    for i, a in enumerate("xyz"):
        columns[f"margin_force_{a}"] = (ds.margin_force.values[:, i], min)
        columns[f"margin_torque_{a}"] = (ds.margin_torque.values[:, i], min)
    columns["runaway_energy"] = (ds.runaway_energy_J.values, max)
    columns["peak_speed"] = (ds.peak_speed_m_s.values, max)
    columns["hold_rms"] = (ds.rms_position_error_m.values, max)
    out, changed = [], False
    for r in rows:
        if r.key not in columns:
            out.append(r)
            continue
        vals, pick = columns[r.key]
        vals = np.where(done, np.asarray(vals, dtype=float), np.nan)
        i = int(np.nanargmin(vals) if pick is min else np.nanargmax(vals))
        v = float(vals[i])
        worse = r.value is None or (v < r.value if pick is min else v > r.value)
        if worse:
            changed = True
            where = f"sweep {path} run {i}" + (f": {params[i]}" if params is not None else "")
            r = dataclasses.replace(r, value=v, point={}, where=where)
        out.append(r)
    return out, (str(path) if changed else None)


def _check_rows(checks) -> list[dict]:
    """The verdict table's rows from :mod:`middeck.sim.requirements` checks."""
    rows = []
    for c in checks:
        value = c.value_text() + (f" ({c.detail})" if c.detail else "")
        rows.append(
            {
                "name": c.name,
                "value": value,
                "limit": c.limit_text(),
                "ok": c.ok,
                "note": "" if c.gating else "design target",
            }
        )
    return rows


class _Cases:
    """The survey at home and the closed-loop hold of each scenario the report shows.

    Each distinct scenario is run once: the base design also appears in its sensitivity pairs
    (for DICE, momentum jets, the thesis atmosphere and 14.7 psi are the base values) and in a
    comparison.
    """

    def __init__(self):
        self._done: dict[str, tuple] = {}

    def get(self, scenario) -> tuple:
        """(home survey Dataset, its peaks, hold Dataset, hold summary) of ``scenario``."""
        from ..sim.run import simulate, summary_of
        from ..sim.survey import survey

        key = json.dumps(scenario.to_dict(), sort_keys=True)
        if key not in self._done:
            env = survey(scenario.with_overrides({"survey.trajectory": "home"}))
            hold_ds = simulate(scenario)
            self._done[key] = (env, _survey_peaks(env), hold_ds, summary_of(hold_ds))
        return self._done[key]


def _survey_peaks(ds) -> dict:
    from ..sim.summary import survey_peaks

    return survey_peaks(ds)


def build_report(
    scenario,
    out: str | Path,
    sweep: str | Path | None = None,
    quiet: bool = False,
    step: str = "x=0.5",
    compare=None,
    envelope: bool = True,
    workers: int | None = 1,
    paths=None,
) -> Path:
    """Run the report's cases and write ``out/index.html`` and ``out/verdict.json``; returns
    the page's path.

    Parameters
    ----------
    scenario : the design to judge.
    out : output folder.
    sweep : optional sweep store whose distributions are added (and whose worst runs enter the
        verdict where they are worse than the envelope's).
    step : the step manoeuvre, ``AXIS=METRES``.
    compare : optional second scenario shown side by side in a comparison section.
    envelope : search the scenario's ``[envelope]`` with ``middeck verify`` and lead with its
        worst cases (when it has one).
    workers : where verify's confirmation runs go (1: this process; see :func:`middeck.verify`).
    paths : optional extra free-flyer paths for the cabin views, a list of ``(label, r_C)`` or
        ``(label, r_C, t_s)`` (``r_C`` (T, 3) [m] in C), drawn after the hold and the step.
    """
    from jinja2 import Environment, PackageLoader, select_autoescape

    from .. import params
    from ..io.atomic import write_text
    from ..plots.cabin import cabin_figure, cabin_scene, dataset_path
    from ..plots.run import hold_figure, step_figure, thruster_curve_figure
    from ..plots.survey import source_figure
    from ..sim import requirements
    from ..sim.requirements import bang_bang_time
    from ..sim.run import parse_step, simulate, summary_of, without_pid
    from ..sim.summary import axis_budget
    from . import cabin3d
    from . import figures as rf

    out = Path(out)
    names = STEPS + (["comparison"] if compare is not None else []) + (["sweep"] if sweep else [])
    names += ["wheels"] if scenario.wheels.enabled else []
    if envelope and scenario.envelope is not None:
        names.insert(names.index("envelope") + 1, "what would make it pass")
    progress = _Steps(names, quiet)
    figs = {}
    cases = _Cases()
    try:
        env, peaks, hold_ds, hold = cases.get(scenario)
        progress("survey")
        progress("hold")
        stp = parse_step(step)
        step_ds = simulate(scenario, step=stp)
        step_sum = summary_of(step_ds)
        progress("step")
        bare_scenario = without_pid(scenario)
        bare = None
        if bare_scenario is not None:
            bare = simulate(bare_scenario, step=stp, on_fault="truncate")
        progress("thesis drive")
        case_checks = requirements.run_checks(scenario, hold, step_sum)
        outcome = requirements.verdict(case_checks)
        checks = _check_rows(case_checks)
        verdict = outcome.ok
        headline = outcome.headline()
        env_part = None
        sweep_worse = None
        if envelope and scenario.envelope is not None:
            from ..verification import verify

            result = verify(scenario, workers=workers)
            rows = result.requirements
            if sweep:
                rows, sweep_worse = _sweep_in_verdict(rows, sweep)
            outcome = requirements.verdict([r.check() for r in rows])
            verdict = outcome.ok and not result.fault
            headline = f"FAULT: {result.fault}" if result.fault else outcome.headline()
            env_part = {
                "why": None if result.explanation is None else result.explanation.to_dict(),
                "envelope": result.envelope,
                "evaluations": result.evaluations,
                "runs": result.runs,
                "rows": [_envelope_row(r) for r in rows],
                "result": result,
            }
        progress("envelope")
        make_pass = None
        if env_part is not None:
            from .design_part import design_part

            make_pass = design_part(scenario, env_part["result"], _png)
            progress("what would make it pass")

        auth = np.asarray(hold["authority"]["force_N"] + hold["authority"]["torque_Nm"])
        scene = cabin_scene(scenario)
        cabin_paths = [
            dataset_path(hold_ds, "hold"),
            dataset_path(step_ds, f"{step} step"),
            *(paths or []),
        ]
        if env_part is not None and env_part["result"].worst_path is not None:
            cabin_paths.append(env_part["result"].worst_path)
        figs["cabin_top"] = _png(cabin_figure(scene, "top", cabin_paths))
        figs["cabin_side"] = _png(cabin_figure(scene, "side", cabin_paths))
        cabin = {
            "html": cabin3d.cabin_3d_html(scene, cabin_paths),
            "jets": [j for j in scene.jets if j.on],
            "off": [j.name for j in scene.jets if not j.on],
            "ventilation": float(np.linalg.norm(scene.ventilation_m_s)),
        }
        budget = _budget_tables(axis_budget(env), auth)
        figs["peaks"] = _png(rf.peak_bars(peaks, min(auth[:3]), min(auth[3:])))
        figs["total"] = _png(
            source_figure(env, "total", "All disturbances at home, in C (force) and D (torque)")
        )
        figs["jets"] = _png(source_figure(env, "air_jets", "Cabin air jets at home"))
        air = None
        if scenario.disturbances.air_field.enabled:
            air = _air_field_part(scenario, env, peaks, hold_ds, step_ds, auth, figs, rf)

        # model sensitivity: three pairs of surveys and hold runs
        pairs = [
            (
                "jets",
                "air-jet model",
                "air_jets",
                "disturbances.air_jets.model",
                ("momentum", "heald1997"),
            ),
            (
                "atmosphere",
                "atmosphere model",
                "drag",
                "disturbances.atmosphere.model",
                ("heald1997", "nrlmsis"),
            ),
            ("pressure", "cabin pressure", "air_jets", "cabin.pressure_psi", (14.7, 10.2)),
            (
                "ventilation",
                "ventilation at the ISS limits",
                "cabin_drag",
                "cabin.ventilation_C_m_s",
                tuple(_ventilation_case(scenario, v) for v in VENTILATION_LIMITS_M_S),
            ),
        ]
        sensitivity = []
        for tag, title, source, key, values in pairs:
            rows = []
            series = []
            for v in values:
                ds, pk, _, hs = cases.get(scenario.with_overrides({key: v}))
                rows.append(
                    {
                        "value": str(v),
                        "peak_force": pk["peak_force_N"][source],
                        "peak_total": pk["peak_force_N"]["total"],
                        "margin_x": hs["margin"]["force"][0],
                        "min_margin": _min_margin(hs),
                        "rms_mm": hs["rms_position_error_m"] * 1e3,
                    }
                )
                series.append(
                    (
                        f"{key.split('.')[-1]} = {v}",
                        ds.time.values,
                        np.linalg.norm(ds[f"force_{source}"].values, axis=-1),
                    )
                )
            figs[f"sens_{tag}"] = _png(
                rf.overlay(
                    series,
                    f"|{src.label(source)} force| [N]",
                    f"{title}: {src.label(source)} force, free-flyer held at home",
                    log=True,
                )
            )
            sensitivity.append(
                {
                    "tag": tag,
                    "title": title,
                    "key": key,
                    "source": source,
                    "source_label": src.label(source),
                    "rows": rows,
                }
            )
            progress(f"sensitivity: {title.split()[0]}")

        thesis_rows = _thesis_rows() if _is_thesis_host(scenario) else []
        progress("thesis comparison")

        # actuators and control
        figs["curve"] = _png(thruster_curve_figure(scenario))
        b = params.allocation_map(scenario)
        f_lo, f_hi = params.thruster_bounds(scenario)
        figs["envelope"] = _png(
            rf.authority_envelope(
                b, f_hi, np.asarray(hold["peak_disturbance"]["force_N"]), f_min=f_lo
            )
        )
        figs["saturation"] = _png(
            rf.saturation_demo(
                b, f_hi, f_lo, residual_weights(b, scenario.allocation.torque_priority)
            )
        )
        axis, dist = next(iter(stp.items()))
        limit = bang_bang_time(dist, auth["xyz".index(axis)], scenario.freeflyer.mass_kg)
        figs["step"] = _png(
            step_figure(
                [step_ds] if bare is None else [bare, step_ds],
                ["with PID"] if bare is None else ["without PID (thesis T(s) alone)", "with PID"],
                axis,
                limit_s=limit,
            )
        )
        figs["hold"] = _png(hold_figure(hold_ds, "Six-channel hold under the full environment"))
        from .air_system import air_system_part

        air_system = air_system_part(scenario, figs, _png)
        progress("figures")
        wheels = None
        if scenario.wheels.enabled:
            wheels = _wheels_part(scenario, hold_ds, hold, figs, rf)
            progress("wheels")

        comparison = None
        if compare is not None:
            comparison = _comparison(scenario, compare, figs, rf, cases)
            progress("comparison")
        sweep_part = None
        if sweep:
            sweep_part = _sweep_section(sweep, figs, rf)
            progress("sweep")
    finally:
        progress.close()

    jenv = Environment(
        loader=PackageLoader("middeck.reporting", "."), autoescape=select_autoescape(["html"])
    )
    jenv.filters["fmt"] = _fmt
    jenv.filters["margin"] = _margin
    sections = _section_numbers(
        comparison is not None, sweep_part is not None, wheels is not None, make_pass is not None
    )
    page = jenv.get_template("template.html").render(
        sec=sections,
        cabin=cabin,
        budget=budget,
        plotly_js=cabin3d.plotly_js(),
        margin=_margin,
        scenario=scenario,
        verdict=verdict,
        checks=checks,
        peaks=peaks,
        sources=src.SOURCES,
        authority=auth,
        figs=figs,
        sensitivity=sensitivity,
        thesis_rows=thesis_rows,
        hold=hold,
        step=step_sum,
        step_axis=axis,
        step_dist=dist,
        bang_bang=limit,
        bare_fault="" if bare is None else bare.attrs.get("fault", ""),
        comparison=comparison,
        sweep=sweep_part,
        air=air,
        wheels=wheels,
        air_system=air_system,
        version=__version__,
        seed=scenario.simulation.seed,
        created=_dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        toml=scenario.to_toml(),
        css=_css(),
        fmt=_fmt,
        headline=headline,
        envelope=env_part,
        sweep_worse=sweep_worse,
        make_pass=make_pass,
    )
    from ..io.atomic import clean_stale_temporaries

    out.mkdir(parents=True, exist_ok=True)
    clean_stale_temporaries(out)
    path = out / "index.html"
    write_text(path, page)
    from ..io.atomic import write_json

    write_json(
        out / "verdict.json",
        {
            "scenario": scenario.name,
            "ok": bool(verdict),
            "headline": headline,
            "envelope": None if env_part is None else env_part["result"].to_dict(),
            "nominal": [c.to_dict() for c in case_checks],
        },
    )
    return path


def _fmt(x, digits=3) -> str:
    if x is None:
        return "-"
    if isinstance(x, str):
        return x
    if isinstance(x, bool):
        return str(x).lower()
    if isinstance(x, (list, tuple)):  # a vector or a subset of an envelope point
        return "[" + ", ".join(_fmt(v, digits) for v in x) + "]"
    if isinstance(x, dict):
        return "{" + ", ".join(f"{k} = {_fmt(v, digits)}" for k, v in x.items()) + "}"
    if not math.isfinite(x):
        return "inf"
    return f"{x:.{digits}g}"


def _margin(x) -> str:
    """A margin in significant figures, ``> 1000`` when huge (:func:`requirements.format_value`)."""
    from ..sim.requirements import format_value

    return "-" if x is None else format_value(x)


def _section_numbers(
    comparison: bool, sweep: bool, wheels: bool = False, make_pass: bool = False
) -> dict[str, int]:
    """Every section's number, in page order (the verdict is 1)."""
    order = ["verdict"] + (["make_pass"] if make_pass else [])
    order += ["cabin", "environment", "sensitivity", "actuators"]
    order += (["wheels"] if wheels else []) + ["control"]
    order += (["comparison"] if comparison else []) + (["sweep"] if sweep else [])
    order.append("provenance")
    return {name: i + 1 for i, name in enumerate(order)}


def _signed(x) -> str:
    """A signed value in three significant figures; an exact zero is "0"."""
    return "0" if x == 0 else f"{x:+.3g}"


def _budget_tables(budget: dict, authority) -> dict:
    """Rows of the per-axis budget tables (force in C, torque in D) from :func:`axis_budget`.

    Each cell is (signed peak, value at the instant of the total's peak, that value's share of
    the axis's authority).
    """
    out = {}
    for q, auth in (("force", authority[:3]), ("torque", authority[3:])):
        part = budget[q]
        rows = []
        for name, b in part["sources"].items():
            cells = [
                (_signed(p), _signed(a), f"{100 * a / au:+.3g} %" if a else "0")
                for p, a, au in zip(b["peak"], b["at_total_peak"], auth, strict=True)
            ]
            rows.append({"name": name, "label": src.label(name), "cells": cells})
        total = [
            (_signed(v), _signed(v), f"{100 * v / au:+.3g} %" if v else "0")
            for v, au in zip(part["total"], auth, strict=True)
        ]
        out[q] = {
            "rows": rows,
            "total": total,
            "time_s": [f"{t:.4g}" for t in part["time_s"]],
            "authority": [f"{a:.3g}" for a in auth],
            "frame": "C" if q == "force" else "D",
            "unit": "N" if q == "force" else "N m",
        }
    return out


def _min_margin(summary) -> float:
    vals = [v for v in summary["margin"]["force"] + summary["margin"]["torque"] if v is not None]
    return min(vals) if vals else math.inf


THESIS_CASES = (
    "drag_200km",
    "drag_400km",
    "srp_start_0s",
    "orbital_offset_nose_forward",
    "orbital_offset_nose_up",
    "fan_forward_single",
    "real_together",
)


VENTILATION_LIMITS_M_S = (0.076, 0.203)
"""The ISS cabin ventilation requirement, 15-40 ft/min."""


def _ventilation_case(scenario, speed: float) -> tuple[float, float, float]:
    """The scenario's ventilation direction (x if none) at the given speed [m/s]."""
    v = np.asarray(scenario.cabin.ventilation_C_m_s, dtype=float)
    n = float(np.linalg.norm(v))
    d = v / n if n > 0 else np.array([1.0, 0.0, 0.0])
    return tuple(round(float(c), 12) for c in d * speed)


def _is_thesis_host(scenario) -> bool:
    """The thesis's survey cases are Shuttle cases: compare only when the host is the Orbiter."""
    return "shuttle" in scenario.host.name.lower()


def _thesis_rows() -> list[dict]:
    from ..sim.summary import survey_peaks
    from ..sim.survey import survey
    from ..sim.thesis import CASES, display_peak

    rows = []
    for case in CASES:
        if case.name not in THESIS_CASES:
            continue
        p = survey_peaks(survey(case.scenario()))
        rows.append(
            {
                "figure": case.figure,
                "title": case.title,
                "force": display_peak(p["peak_force_N"][case.source]),
                "torque": display_peak(p["peak_torque_Nm"][case.source]),
                "thesis": f"{case.thesis_says} [{case.says_source}]",
            }
        )
    return rows


def _comparison(a, b, figs, rf, cases) -> dict:
    """Two designs side by side: which disturbances dominate, and the margins."""
    out = {"names": [a.name, b.name], "rows": [], "margins": []}
    peaks = []
    for sc in (a, b):
        _, p, _, h = cases.get(sc)
        peaks.append(p)
        auth = min(h["authority"]["force_N"])
        out["margins"].append(
            {
                "name": sc.name,
                "flyer": sc.freeflyer.name,
                "mass_kg": sc.freeflyer.mass_kg,
                "thrusters": len(sc.thrusters.units),
                "allocation": sc.allocation.method,
                "authority_N": auth,
                "force": h["margin"]["force"],
                "torque": h["margin"]["torque"],
                "smallest": _min_margin(h),
                "runaway_J": h["runaway"]["impact_energy_J"],
                "rms_mm": h["rms_position_error_m"] * 1e3,
            }
        )
    names = src.FORCE_SOURCES

    def force(p, name):
        return p["peak_force_N"][name]

    for name in src.NAMES:
        a_f, b_f = force(peaks[0], name), force(peaks[1], name)
        out["rows"].append(
            {
                "source": src.label(name),
                "a": a_f,
                "b": b_f,
                "a_share": None if a_f is None else a_f / out["margins"][0]["authority_N"],
                "b_share": None if b_f is None else b_f / out["margins"][1]["authority_N"],
                "at": peaks[0]["peak_torque_Nm"][name],
                "bt": peaks[1]["peak_torque_Nm"][name],
            }
        )
    out["dominant"] = [src.label(max(names, key=lambda s, p=p: force(p, s))) for p in peaks]
    # pass or fail per requirement, each design held to its own scenario's limits (the hold)
    from ..sim import requirements

    per = [{c.key: c for c in requirements.run_checks(sc, cases.get(sc)[3])} for sc in (a, b)]
    out["checks"] = [
        {
            "name": ca.name,
            "gating": ca.gating,
            "cells": [
                None if c is None else {"value": c.value_text(), "limit": c.limit_text(),
                                        "ok": c.ok}
                for c in (ca, per[1].get(key))
            ],
        }
        for key, ca in per[0].items()
    ]  # fmt: skip
    from ..plots.style import escape_text

    figs["compare"] = _png(
        rf.comparison_bars(
            [
                (escape_text(a.name), [force(peaks[0], s) for s in names]),
                (escape_text(b.name), [force(peaks[1], s) for s in names]),
            ],
            [src.label(s) for s in names],
            "peak force [N]",
            "Peak disturbance force per source, at home",
            references=[m["authority_N"] for m in out["margins"]],
        )
    )
    return out


def _sweep_section(path, figs, rf) -> dict:
    from ..sim.requirements import batch_checks, speed_limit
    from ..sweep.summary import load

    ds, base = load(path)
    done = np.asarray(ds.done.values) > 0
    ok = done & (np.asarray(ds.status.values) == 0)
    margin = np.minimum(
        np.nanmin(ds.margin_force.values, axis=1), np.nanmin(ds.margin_torque.values, axis=1)
    )
    req = base.requirements
    figs["sweep"] = _png(
        rf.histograms(
            [
                ("smallest authority margin", margin[ok], req.min_margin, "above"),
                (
                    "RMS position error [m]",
                    ds.rms_position_error_m.values[ok],
                    req.hold_rms_error_m,
                    "below",
                ),
                ("max position error [m]", ds.max_position_error_m.values[ok], None, ""),
                ("peak speed [m/s]", ds.peak_speed_m_s.values[ok], speed_limit(base), "below"),
            ]
        )
    )
    done_ok = np.asarray(ds.done.values) > 0
    checks = {k: v[done_ok] for k, v in batch_checks(ds, base).items()}
    from ..verification.explain import case_words

    covered = []  # what the sweep varied, and over what (the rest is the base scenario)
    for key in ds.attrs.get("swept_keys", []):
        if key not in ds.variables:
            continue
        vals = np.asarray(ds[key].values)[done_ok]
        if vals.dtype.kind == "f" and vals.ndim == 1:
            uniq = np.unique(vals[np.isfinite(vals)])
            covered.append(
                f"{key} " + (", ".join(f"{v:g}" for v in uniq) if uniq.size <= 6
                             else f"{uniq.min():g} to {uniq.max():g} ({uniq.size} values)")
            )  # fmt: skip
        else:
            covered.append(f"{key} ({len({str(v) for v in vals.tolist()})} values)")
    fixed = {
        k: v
        for k, v in (
            ("host.attitude.forward_surface", base.host.attitude.forward_surface),
            ("host.attitude.earth_surface", base.host.attitude.earth_surface),
        )
        if not any(c.startswith("host.attitude") for c in covered)
    }
    return {
        "covered": covered,
        "fixed": case_words(fixed) if base.host.attitude.mode == "lvlh" and fixed else "",
        "path": str(path),
        "runs": int(done.size),
        "done": int(done.sum()),
        "faults": int((done & ~ok).sum()),
        "checks": [
            {
                "name": k,
                "met": int(v.sum()),
                "n": int(v.size),
                "fraction": float(v.mean()) if v.size else float("nan"),
            }
            for k, v in checks.items()
        ],
    }


def _air_field_part(scenario, env, peaks, hold_ds, step_ds, auth, figs, rf) -> dict:
    """The air field's figures (a speed slice with the paths; its force at home) and its share
    of the disturbance budget: of the peak total at home, of the hold's RMS total, of the
    smallest force authority."""
    from .. import params
    from ..plots.survey import source_figure
    from ..sim.run import summary_of

    field = params.air_field_params(scenario, scenario.simulation.duration_s)
    paths = [("hold", hold_ds.position.values), ("step", step_ds.position.values)]
    box = scenario.box_C_m()
    figs["air_field_slice"] = _png(rf.air_field_slice(field, *box, paths))
    figs["air_field"] = _png(source_figure(env, "air_field", "Cabin air field at home"))

    def rms(name):
        return float(np.sqrt(np.nanmean(np.sum(hold_ds[name].values ** 2, axis=-1))))

    peak, total = peaks["peak_force_N"]["air_field"], peaks["peak_force_N"]["total"]
    af = scenario.disturbances.air_field
    return {
        "file": af.file,
        "combine": af.combine,
        "superseded": ", ".join(params.air_field_supersedes(scenario)) or "none",
        "peak_N": peak,
        "peak_torque_Nm": peaks["peak_torque_Nm"]["air_field"],
        "share_of_peak_total": peak / total if total > 0 else None,
        "share_of_hold_rms": rms("force_air_field") / max(rms("force_total"), 1e-300),
        "share_of_authority": peak / float(np.min(auth[:3])),
        "outside_s": summary_of(hold_ds)["air_field_outside_s"],
    }


def _wheels_part(scenario, hold_ds, hold, figs, rf) -> dict:
    """The reaction wheels' section: the wheel set, the hold's wheel speeds, momentum and
    dumping (against the same hold without momentum management) and the wheel numbers."""
    from ..sim.run import simulate

    w = hold["wheels"]
    no_dump = None
    if scenario.wheels.management.form != "off":
        off = scenario.with_overrides({"wheels.management.form": "off"})
        no_dump = simulate(off, on_fault="truncate")
    figs["wheels"] = _png(rf.wheel_hold(hold_ds, w["capacity_Nms"], no_dump))
    rows = []
    for i, u in enumerate(scenario.wheels.units):
        rows.append(
            {
                "name": u.name,
                "axis": ", ".join(f"{c:.3g}" for c in u.axis_D),
                "capacity_mNms": 1e3 * u.spin_inertia_kg_m2 * u.speed_limit_rad_s,
                "torque_mNm": 1e3 * u.torque_limit_Nm,
                "peak_fraction": 100 * w["peak_speed_fraction"][i],
                "no_dump_fraction": None
                if no_dump is None
                else 100 * float(no_dump.wheel_peak_speed_fraction.values[i]),
                "authority_mNm": 1e3 * w["authority_along_Nm"][i],
                "dump_time_s": w["full_dump_time_s"][i],
                "dump_time_law_s": w["full_dump_time_law_s"][i],
            }
        )
    m = scenario.wheels.management
    return {
        "mode": scenario.wheels.mode,
        "management": m.form,
        "gain": m.gain_per_s,
        "threshold_mNms": 1e3 * m.threshold_Nms,
        "release_mNms": 1e3 * m.release_Nms,
        "rows": rows,
        "events": w["dump_events"],
        "fraction": 100 * w["dump_fraction"],
        "margin": w["dumping_margin"],
        "hold_torque_mNm": [1e3 * v for v in w["peak_hold_torque_Nm"]],
        "authority_mNm": [1e3 * v for v in w["authority_Nm"]],
        "need_mNm": [1e3 * v for v in w["need_Nm"]],
        "peak_dump_mNm": [1e3 * v for v in w["peak_dump_torque_Nm"]],
    }


def _css() -> str:
    from importlib import resources

    return resources.files("middeck.reporting").joinpath("style.css").read_text(encoding="utf-8")
