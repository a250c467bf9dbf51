"""Figures of a study, drawn from its run directory (dissertation Fig 16-40).

One function per figure, each taking data and returning a
:class:`matplotlib.figure.Figure` (Agg canvas: no display is needed and
pyplot is never imported).  The data come from :mod:`codesign.replay`
(the replayed outer loop, the rerun confirmation and Table 16 episodes, all
from a :class:`codesign.rundir.StudyRun`) and from bench/pareto.py's output
(:func:`read_pareto`).

:func:`render_figures` draws every figure a run supports and writes the
PNGs; the HTML report (:mod:`codesign.report`) embeds them.  See
docs/report.md.
"""
from __future__ import annotations

import logging
import math
import pathlib
from dataclasses import dataclass

import numpy as np

from .bundled import recorded_pareto
from .replay import (CaseTrace, InnerTrace, OuterIteration, ReplayError, confirmation_trace, inner_record,
                     kept_batch_design, replay_noise_model, replay_outer, trace_comparison, trace_inner)
from .rundir import StudyRun

__all__ = ["FigureError", "FigureInfo", "read_pareto", "plot_response_surfaces", "plot_inner_exploration",
           "plot_inner_surfaces", "plot_rgp_comparison", "plot_pareto", "plot_case_series", "plot_flight_paths",
           "plot_attitude", "plot_traces", "render_figures", "default_pareto", "choose_times", "objective_label",
           "instantaneous_label", "FIGURE_DPI", "FEASIBLE_CONTOUR"]

log = logging.getLogger(__name__)

FIGURE_DPI = 110
_CASE_COLOURS = {"optimal system": "#d62728", "optimal plant, nominal controller": "#ff7f0e",
                 "nominal plant, optimal controller": "#1f77b4", "nominal system": "#7f7f7f"}
# Short axis labels of the bundled BAT's names (the FMU's descriptions are sentences)
_LABELS = {
    "x_cm": "x_cm, centre of mass (fraction of body length)",
    "K_A": "K_A, stabiliser area scale (–)",
    "K_A_H": "K_A_H, horizontal-stabiliser scale (–)",
    "K_A_V": "K_A_V, vertical-stabiliser scale (–)",
    "net_buoyancy": "net_buoyancy, (B − W)/W (–)",
    "theta_sp": "theta_sp, pitch set-point (deg)",
    "phi_sp": "phi_sp, roll set-point (deg)",
    "z_sp": "z_sp, altitude set-point (m)",
    "a_sq": "a_sq, square-wave roll amplitude (deg)",
    "T_sq": "T_sq, square-wave period (s)",
    "Theta_lim": "Theta_lim, tacking azimuth (deg)",
    "beta_bar_sp": "beta_bar_sp, sideslip design variable (deg)",
    "v_cw_sp": "v_cw_sp, crosswind velocity target (m/s)",
}


class FigureError(RuntimeError):
    """A figure that cannot be drawn from this run (the message says why)."""


# =========================================================================== Pareto fronts (bench output)

def read_pareto(path):
    """bench/pareto.py's pareto.md (a file or its folder): (title, {adapter: [(threshold, mean t_c, mean J,
    converged)]}, y label).  Rows without a mean convergence time are kept with t_c = None."""
    path = pathlib.Path(path)
    if path.is_dir():
        path = path / "pareto.md"
    lines = path.read_text().splitlines()
    title = lines[0].strip() if lines else ""
    fronts, ylabel, in_table = {}, "mean J", False
    for line in lines:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and len(cells) >= 5 and cells[1] == "threshold" and "convergence" in cells[2]:
            ylabel, in_table = cells[3], True
            continue
        if not in_table:
            continue
        if not line.startswith("|"):
            if fronts:
                break
            continue
        if set(cells[0]) <= set("-: "):
            continue
        try:
            threshold = float(cells[1])
            J = float(cells[3])
        except ValueError:
            continue
        t_c = None if cells[2] in ("-", "") else float(cells[2])
        fronts.setdefault(cells[0], []).append((threshold, t_c, J, cells[4]))
    if not fronts:
        raise FigureError(f"{path}: no Pareto table found")
    return title, fronts, ylabel


# =========================================================================== plots

def _figure(width, height):
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), layout="constrained")


def _label(name, unit=None):
    if name in _LABELS:
        return _LABELS[name]
    if unit in (None, "", "1"):
        return f"{name} (–)"
    return f"{name} ({unit})"


def objective_label(scenario_or_kind, short=False):
    """Axis label of the study's index J with its equation and unit (an
    expression objective's text when a scenario is given)."""
    kind = scenario_or_kind if isinstance(scenario_or_kind, str) else scenario_or_kind.objective
    if kind == "quality_of_flight":
        return "J, quality of flight (eq 22, s)" if short else "J, quality of flight (eq 22, s); lower is better"
    if kind == "power_factor":
        return ("J, mean power factor (eq 24, –)" if short else
                "J, mean power factor (eq 24, –); higher is better")
    spec = None if isinstance(scenario_or_kind, str) else scenario_or_kind.objective_spec
    return f"J = {spec.text}" if spec is not None else "J (expression objective)"


def instantaneous_label(kind, integrand=""):
    """Label of the instantaneous index J_inst (an expression's integrand when given)."""
    if kind == "quality_of_flight":
        return r"$J_\mathrm{inst} = k_1\Phi^2 + k_2\psi^2 + k_3\phi^2$ (eq 21, –)"
    if kind == "power_factor":
        return r"$J_\mathrm{inst}$, power factor (eq 23, –)"
    return r"$J_\mathrm{inst}$" + (f" = {integrand}" if integrand else "")


def _cmap(sense):
    """Better values are bright in every figure."""
    return "viridis_r" if sense == "min" else "viridis"


def _levels(values, n=14):
    from matplotlib.ticker import MaxNLocator

    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    lo, hi = (float(values.min()), float(values.max())) if values.size else (0.0, 1.0)
    if hi - lo <= 1e-12 * max(1.0, abs(hi)):
        lo, hi = lo - 0.5 * max(abs(lo), 1e-6) * 1e-3, hi + 0.5 * max(abs(hi), 1e-6) * 1e-3
    return MaxNLocator(n).tick_values(lo, hi)


def _grid_axes(n, max_cols=2, panel=(4.6, 3.8), extra_height=0.9):
    cols = min(n, max_cols if n <= 4 else 3)
    rows = int(math.ceil(n / cols))
    fig = _figure(panel[0] * cols + 1.0, panel[1] * rows + extra_height)
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    return fig, list(axes.ravel()[:n])


def _masked_surface(ax, x, y, Z, keep, cmap, levels):
    """Filled contours of Z (ny, nx) with the rejected nodes (keep False)
    covered by grey hatching and the reduced space outlined."""
    cs = ax.contourf(x, y, Z, levels=levels, cmap=cmap, extend="both")
    rejected = (~keep).astype(float)
    if rejected.any():
        ax.contourf(x, y, rejected, levels=[0.5, 1.5], colors=["#d9d9d9"], hatches=["///"], alpha=0.93)
        if keep.any():
            ax.contour(x, y, rejected, levels=[0.5], colors="0.25", linewidths=0.9)
    return cs


def _proxy_rejected(label="rejected (outside the reduced space)"):
    from matplotlib.patches import Patch

    return Patch(facecolor="#d9d9d9", edgecolor="0.4", hatch="///", label=label)


#: The learned failure boundary is drawn where P(success) crosses this.
FEASIBLE_CONTOUR = 0.5


def plot_response_surfaces(iterations: list[OuterIteration], scenario):
    """Fig 30/33/35/36/38: the outer response surface after each iteration
    over the reduced design space, rejected candidates masked, with the
    episodes of the iteration, the failed ones, earlier ones, the batch
    proposed next, the perceived optimum and, once an episode has failed,
    the learned failure boundary (P(success) = 0.5)."""
    from matplotlib.lines import Line2D

    if not iterations:
        raise FigureError("no finished iteration to draw")
    space = scenario.design
    d = len(space.names)
    units = [u[0] for u in space.units]
    factors = np.array([u[1] for u in space.units])
    cand = iterations[0].candidates
    n_axis = [int(k) for k in cand.points_per_axis]
    typed_points = cand.points / factors
    axes_values = [np.linspace(space.lower[i], space.upper[i], n_axis[i]) / factors[i] for i in range(d)]
    cmap = _cmap(scenario.sense)
    fig, axes = _grid_axes(len(iterations))
    slice_note = ""
    if d >= 2:
        i0, i1 = 0, 1
        best = iterations[-1].best / factors
        fixed = {k: int(np.argmin(np.abs(axes_values[k] - best[k]))) for k in range(2, d)}
        if fixed:
            slice_note = ("; slice through the final perceived optimum at "
                          + ", ".join(f"{space.names[k]} = {axes_values[k][j]:.4g}" for k, j in fixed.items()))
        index = tuple(slice(None) if k in (i0, i1) else fixed[k] for k in range(d))

        def plane(values):
            return np.asarray(values).reshape(n_axis)[index].T  # (n1, n0): rows follow the second variable

        kept = np.concatenate([plane(it.mean)[plane(it.mask)] for it in iterations])
        levels = _levels(kept if kept.size else np.concatenate([it.mean for it in iterations]))
        cs = None
        for ax, it in zip(axes, iterations):
            cs = _masked_surface(ax, axes_values[i0], axes_values[i1], plane(it.mean), plane(it.mask), cmap, levels)
            if _has_boundary(it):  # the learned failure boundary
                P = plane(it.feasible)
                if P.min() < FEASIBLE_CONTOUR < P.max():  # in this slice
                    ax.contour(axes_values[i0], axes_values[i1], P, levels=[FEASIBLE_CONTOUR], colors="black",
                               linewidths=1.6, linestyles="--", zorder=2)
            _scatter_outer(ax, it, factors, (i0, i1))
            ax.set_xlabel(_label(space.names[i0], units[i0]))
            ax.set_ylabel(_label(space.names[i1], units[i1]))
            ax.set_xlim(axes_values[i0][0], axes_values[i0][-1])
            ax.set_ylim(axes_values[i1][0], axes_values[i1][-1])
            ax.set_title(_outer_title(it, space, factors), fontsize=9)
        fig.colorbar(cs, ax=axes, label="predicted " + objective_label(scenario, short=True)
                     + ("\nlower is better" if scenario.sense == "min" else "\nhigher is better"), shrink=0.9)
    else:
        x = typed_points[:, 0]
        for ax, it in zip(axes, iterations):
            sd = np.sqrt(np.maximum(it.var, 0.0))
            ax.fill_between(x, it.mean - it.k_conf * sd, it.mean + it.k_conf * sd, color="C0", alpha=0.2)
            ax.plot(x, it.mean, color="C0")
            for lo, hi in _runs(x, ~it.mask):
                ax.axvspan(lo, hi, facecolor="#d9d9d9", hatch="///", edgecolor="0.5", alpha=0.8, lw=0)
            if len(it.ok_points):
                ax.plot(it.ok_points[:, 0] / factors[0], it.ok_J, "o", color="#d62728", mec="white", clip_on=False)
            for p in it.failed_points:
                ax.axvline(p[0] / factors[0], color="black", lw=0.8, ls="--")
            if _has_boundary(it):  # the learned failure boundary: where P(success) crosses 0.5
                above = it.feasible >= FEASIBLE_CONTOUR
                for k in np.flatnonzero(above[1:] != above[:-1]):
                    ax.axvline(0.5 * (x[k] + x[k + 1]), color="black", lw=1.6, ls=":")
            ax.plot(it.best[0] / factors[0], it.predicted_J, marker="*", color="white", mec="black", mew=1.3, ms=16,
                    zorder=6, clip_on=False)
            ax.set_xlabel(_label(space.names[0], units[0]))
            ax.set_ylabel("predicted " + objective_label(scenario, short=True))
            ax.set_title(_outer_title(it, space, factors), fontsize=9)
    star = Line2D([], [], ls="", marker="*", color="white", mec="black", ms=13, label="perceived optimum p*")
    episodes = Line2D([], [], ls="", marker="o", color="#d62728", mec="white", ms=7, label="episodes of this iteration")
    if d >= 2:
        handles = [episodes, Line2D([], [], ls="", marker="x", color="black", ms=7, mew=1.6, label="failed episodes"),
                   Line2D([], [], ls="", marker=".", color="0.35", ms=6, label="earlier iterations"),
                   Line2D([], [], ls="", marker="D", mfc="none", mec="black", ms=6, label="batch proposed next"),
                   star, _proxy_rejected()]
        if any(_has_boundary(it) for it in iterations):
            handles.append(Line2D([], [], color="black", lw=1.6, ls="--",
                                  label=f"P(success) = {FEASIBLE_CONTOUR:g} (learned failure boundary)"))
    else:
        from matplotlib.patches import Patch

        handles = [Line2D([], [], color="C0", label="predicted mean"),
                   Patch(color="C0", alpha=0.2, label=f"+- {iterations[0].k_conf:g} sd (the reduction's bound)"),
                   episodes, Line2D([], [], color="black", lw=0.8, ls="--", label="failed episodes"), star,
                   _proxy_rejected()]
        if any(_has_boundary(it) for it in iterations):
            handles.append(Line2D([], [], color="black", lw=1.6, ls=":",
                                  label=f"P(success) = {FEASIBLE_CONTOUR:g} (learned failure boundary)"))
    fig.legend(handles=handles, loc="outside lower center", ncols=3, fontsize=8, frameon=False)
    fig.suptitle(f"{scenario.name}: outer response surface after each iteration ({scenario.outer.strategy})"
                 + slice_note, fontsize=10)
    return fig


def _has_boundary(it):
    """Whether the learned P(success) of an iteration crosses the drawn level anywhere (the legend names the
    boundary only then: with one failure among many successes the fit is often a flat P, a failure rate)."""
    return it.feasible is not None and it.feasible.min() < FEASIBLE_CONTOUR < it.feasible.max()


def _outer_title(it, space, factors):
    best = ", ".join(f"{v:.4g}" for v in it.best / factors)
    return (f"after iteration {it.iteration}: J^ = {it.predicted_J:.4g} +- {it.predicted_sd:.2g} at ({best})\n"
            f"{it.reduced_percent:.1f} % rejected, {len(it.ok_points)} ok, {len(it.failed_points)} failed")


def _scatter_outer(ax, it, factors, axes_ix):
    i0, i1 = axes_ix

    def xy(P):
        P = np.asarray(P).reshape(-1, len(factors)) / factors
        return P[:, i0], P[:, i1]

    kw = dict(ls="", clip_on=False)  # designs on the bounds stay whole
    if len(it.earlier_points):
        ax.plot(*xy(it.earlier_points), marker=".", color="0.35", ms=5, zorder=3, **kw)
    if len(it.ok_points):
        ax.plot(*xy(it.ok_points), marker="o", color="#d62728", mec="white", ms=7, zorder=4, **kw)
    if len(it.failed_points):
        ax.plot(*xy(it.failed_points), marker="x", color="black", ms=7, mew=1.6, zorder=4, **kw)
    if it.next_batch is not None and len(it.next_batch):
        ax.plot(*xy(it.next_batch), marker="D", mfc="none", mec="black", ms=6, zorder=5, **kw)
    ax.plot(*xy(it.best), marker="*", color="white", mec="black", mew=1.3, ms=16, zorder=6, **kw)


def _runs(x, flags):
    """Contiguous [lo, hi] spans of x (sorted grid) where flags is True, widened by half a step."""
    x = np.asarray(x)
    step = float(np.median(np.diff(x))) if x.size > 1 else 1.0
    spans, start = [], None
    for i, f in enumerate(flags):
        if f and start is None:
            start = i
        if start is not None and (not f or i == len(flags) - 1):
            end = i if f else i - 1
            spans.append((x[start] - step / 2, x[end] + step / 2))
            start = None
    return spans


def _time_colours(t, t_max):
    from matplotlib.colors import Normalize

    return Normalize(0.0, max(float(t_max), 1e-9))


def _inner_title(trace):
    design = ", ".join(f"{n} = {v:.4g}" for n, v in trace.design.items())
    what = "confirmation episode" if trace.role == "confirm" else "best batch episode"
    law = {"rgp": "RGP-C" if not trace.settings.get("white_noise") else "plain RGP",
           "extremum_seeking": "extremum seeking", "entropy_doe": "entropy DoE"}.get(trace.kind, trace.kind)
    return f"{law}, {what} at {design}"


def plot_inner_exploration(trace: InnerTrace):
    """Fig 16 (1D), 20 and 26 (2D): the commanded controller parameters of
    an episode coloured by time, with the reduced space over time, the
    warm-up and the evaluation window."""
    from matplotlib.cm import ScalarMappable
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    d = len(trace.names)
    t_all = trace.column("time")
    P_all = np.column_stack([trace.column(n) for n in trace.names]) / trace.factors if trace.trace.size else \
        np.zeros((0, d))
    t_end = float(t_all[-1]) if t_all.size else 1.0
    norm = _time_colours(t_all, t_end)
    cmap = "viridis"
    bounds = _reduced_bounds(trace)
    handles = []
    if d == 2:
        fig = _figure(12.0, 5.6)
        gs = fig.add_gridspec(2, 2, width_ratios=[1.25, 1.0])
        ax = fig.add_subplot(gs[:, 0])
        time_axes = [fig.add_subplot(gs[0, 1])]
        time_axes.append(fig.add_subplot(gs[1, 1], sharex=time_axes[0]))
        _final_reduced_overlay(ax, trace)
        ax.scatter(P_all[:, 0], P_all[:, 1], c=t_all, cmap=cmap, norm=norm, s=4, rasterized=True, zorder=3)
        ax.plot(*P_all[0], "s", color="black", ms=7, zorder=5, clip_on=False)
        ax.plot(*trace.best, "*", color="white", mec="black", mew=1.3, ms=16, zorder=6, clip_on=False)
        ax.set_xlim(trace.lower[0], trace.upper[0])
        ax.set_ylim(trace.lower[1], trace.upper[1])
        ax.set_xlabel(_label(trace.names[0], trace.units[0]))
        ax.set_ylabel(_label(trace.names[1], trace.units[1]))
        ax.set_title("path through the controller space", fontsize=9)
        fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax, label="time (s)")
        handles += [Line2D([], [], ls="", marker="s", color="black", label="start"),
                    Line2D([], [], ls="", marker="*", color="white", mec="black", ms=12,
                           label="converged optimum p_c*")]
        if trace.basis is not None and trace.snapshots and trace.snapshots[-1][3] is not None:
            handles.append(_proxy_rejected("rejected by t_c"))
    else:
        fig = _figure(9.5, 2.9 * d + 0.9)
        time_axes = list(fig.subplots(d, 1, sharex=True, squeeze=False)[:, 0])
    for k, ax_t in enumerate(time_axes[:d]):
        _phase_spans(ax_t, trace)
        if bounds is not None:
            ax_t.fill_between(bounds[0], bounds[1][:, k], bounds[2][:, k], step="post", color="C2", alpha=0.22,
                              lw=0)
        sc = ax_t.scatter(t_all, P_all[:, k], c=t_all, cmap=cmap, norm=norm, s=3, rasterized=True, zorder=3)
        ax_t.set_ylabel(f"{trace.names[k]} ({trace.units[k]})" if d == 2 else _label(trace.names[k], trace.units[k]))
        span = trace.upper[k] - trace.lower[k]
        ax_t.set_ylim(trace.lower[k] - 0.03 * span, trace.upper[k] + 0.03 * span)
        ax_t.set_xlim(0, t_end)
        ax_t.grid(alpha=0.25)
    time_axes[d - 1].set_xlabel("time (s)")
    if d != 2:
        fig.colorbar(sc, ax=time_axes, label="time (s)")
    handles += [Patch(color="0.85", alpha=0.7, label="warm-up at the initial values"),
                Patch(color="#fdd49e", alpha=0.5, label="evaluation window at p_c* (eq 51)")]
    if bounds is not None:
        handles.append(Patch(color="C2", alpha=0.35, label="extent of the reduced space"))
    fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 3), fontsize=8, frameon=False)
    conv = (f"converged at t_c = {trace.t_c:.0f} s" if trace.converged else
            f"not converged: frozen at t = {trace.t_c:.0f} s")
    fig.suptitle(f"{_inner_title(trace)}: exploration, {conv}", fontsize=10)
    return fig


def _phase_spans(ax, trace):
    ax.axvspan(0, trace.warmup, color="0.85", alpha=0.7, lw=0)
    if all(math.isfinite(w) for w in trace.window):
        ax.axvspan(trace.window[0], trace.window[1], color="#fdd49e", alpha=0.5, lw=0)


def _reduced_bounds(trace):
    """(times, lower (k, d), upper (k, d)) of the reduced space's extent over time, typed units."""
    if trace.basis is None or not trace.snapshots or trace.snapshots[0][3] is None:
        return None
    times, lo, hi = [], [], []
    for t, _, _, mask in trace.snapshots:
        if mask is None or not mask.any():
            continue
        times.append(t)
        lo.append(trace.basis[mask].min(axis=0))
        hi.append(trace.basis[mask].max(axis=0))
    if not times:
        return None
    end = trace.window[1] if math.isfinite(trace.window[1]) else times[-1]
    times.append(max(end, times[-1]))
    lo.append(lo[-1])
    hi.append(hi[-1])
    return np.array(times), np.array(lo), np.array(hi)


def _basis_grid(trace):
    """(x, y, reshape) for a 2D basis on a regular grid (last parameter fastest)."""
    n0, n1 = (int(k) for k in trace.points_per_dim)
    x = trace.basis[::n1, 0][:n0]
    y = trace.basis[:n1, 1]

    def reshape(v):
        return np.asarray(v).reshape(n0, n1).T

    return x, y, reshape


def _final_reduced_overlay(ax, trace):
    if trace.basis is None or not trace.snapshots or trace.snapshots[-1][3] is None or trace.points_per_dim is None:
        return
    x, y, reshape = _basis_grid(trace)
    rejected = reshape(~trace.snapshots[-1][3]).astype(float)
    if rejected.any():
        ax.contourf(x, y, rejected, levels=[0.5, 1.5], colors=["#d9d9d9"], hatches=["///"], alpha=0.8, zorder=1)
        ax.contour(x, y, rejected, levels=[0.5], colors="0.25", linewidths=0.9, zorder=2)


def choose_times(trace: InnerTrace, n=4):
    """n snapshot times spread over the adaptation (the last one at t_c)."""
    if not trace.snapshots:
        return []
    times = np.array([s[0] for s in trace.snapshots])
    t0, t1 = times[0], times[-1]
    wanted = [t0 + f * (t1 - t0) for f in np.linspace(0.2, 1.0, n)]
    picks = []
    for w in wanted:
        i = int(np.searchsorted(times, w + 1e-9) - 1)
        i = max(i, 0)
        if i not in picks:
            picks.append(i)
    return picks


def plot_inner_surfaces(trace: InnerTrace, picks=None):
    """Fig 21 and 28: the adapter's response surface (RGP-C mean) over the
    reduced controller space at chosen times; for 1D, the mean curves."""
    if trace.basis is None or not trace.snapshots:
        raise FigureError(f"the {trace.kind} inner loop keeps no response surface over its space")
    picks = choose_times(trace) if picks is None else picks
    d = len(trace.names)
    cmap = _cmap(trace.sense)
    snaps = [trace.snapshots[i] for i in picks]
    if d == 1:
        fig = _figure(8.5, 4.6)
        ax = fig.subplots()
        x = trace.basis[:, 0]
        colours = _time_colours(None, snaps[-1][0])
        from matplotlib import colormaps
        cm = colormaps["viridis"]
        for t, mean, var, mask in snaps:
            c = cm(colours(t))
            ax.plot(x, np.where(mask, mean, np.nan), color=c, lw=2.2, label=f"t = {t:.0f} s, "
                    f"{100 * mask.mean():.0f} % of the space left")
            ax.plot(x, mean, color=c, lw=0.8, ls=":")
        t, mean, var, mask = snaps[-1]
        if var is not None:
            sd = np.sqrt(np.maximum(var, 0))
            ax.fill_between(x, mean - trace.k_conf * sd, mean + trace.k_conf * sd, color=cm(1.0), alpha=0.15,
                            label=f"+- {trace.k_conf:g} sd at t = {t:.0f} s")
        ax.set_xlabel(_label(trace.names[0], trace.units[0]))
        ax.set_ylabel("mean of " + _instantaneous(trace))
        ax.legend(fontsize=8, title="solid: reduced space; dotted: rejected", title_fontsize=8)
        fig.suptitle(f"{_inner_title(trace)}: mean function over the reduced space", fontsize=10)
        return fig
    if d != 2 or trace.points_per_dim is None:
        raise FigureError("the reduced controller space is drawn for one or two adapted parameters")
    from matplotlib import patheffects

    outline = [patheffects.Stroke(linewidth=2.4, foreground="0.15"), patheffects.Normal()]
    x, y, reshape = _basis_grid(trace)
    fig, axes = _grid_axes(len(snaps), panel=(4.4, 3.7), extra_height=0.7)
    kept = np.concatenate([np.asarray(m)[k] for _, m, _, k in snaps])
    levels = _levels(kept)
    cs = None
    for ax, (t, mean, var, mask) in zip(axes, snaps):
        cs = _masked_surface(ax, x, y, reshape(mean), reshape(mask), cmap, levels)
        upto = trace.t <= t + 1e-9
        ax.plot(trace.p[upto, 0], trace.p[upto, 1], color="white", lw=1.0, path_effects=outline)
        ax.plot(*trace.p[upto][-1], "o", color="#d62728", mec="white", ms=7, clip_on=False, zorder=5)
        ax.set_title(f"t = {t:.0f} s: {100 * mask.mean():.1f} % of the space left", fontsize=9)
        ax.set_xlabel(_label(trace.names[0], trace.units[0]))
        ax.set_ylabel(_label(trace.names[1], trace.units[1]))
    from matplotlib.lines import Line2D
    fig.colorbar(cs, ax=axes, label="RGP mean of " + _instantaneous(trace), shrink=0.9)
    fig.legend(handles=[Line2D([], [], color="white", lw=1.0, path_effects=outline, label="commanded path so far"),
                        Line2D([], [], ls="", marker="o", color="#d62728", mec="white", label="commanded now"),
                        _proxy_rejected()], loc="outside lower center", ncols=3, fontsize=8, frameon=False)
    fig.suptitle(f"{_inner_title(trace)}: reduced space and response surface", fontsize=10)
    return fig


def _instantaneous(trace, plain=False):
    """The J_inst label of an inner trace; a trace without its objective (made by hand) is the BAT's by its sense.
    ``plain``: an expression's label without mathtext (for captions)."""
    kind = trace.objective or ("quality_of_flight" if trace.sense == "min" else "power_factor")
    if plain and kind == "expression":
        return "J_inst" + (f" = {trace.integrand}" if trace.integrand else "")
    return instantaneous_label(kind, trace.integrand)


def plot_rgp_comparison(trace: InnerTrace):
    """Fig 17: RGP-C and plain RGP mean functions against the raw J_inst (1D)."""
    if len(trace.names) != 1:
        raise FigureError("Fig 17 is drawn for a one-parameter inner loop "
                          f"(this one adapts {', '.join(trace.names)})")
    other_label, other_mean = replay_noise_model(trace)
    white = bool(trace.settings.get("white_noise", False))
    own_label = "plain RGP (white noise)" if white else "RGP-C (colored noise)"
    t, mean, var, mask = trace.snapshots[-1]
    x = trace.basis[:, 0]
    fig = _figure(8.5, 4.8)
    ax = fig.subplots()
    ax.plot(trace.p[:, 0], trace.J_inst, ".", color="0.55", ms=1.5, alpha=0.35, rasterized=True,
            label=f"raw J_inst ({len(trace.J_inst)} samples)")
    if var is not None:
        sd = np.sqrt(np.maximum(var, 0))
        ax.fill_between(x, mean - trace.k_conf * sd, mean + trace.k_conf * sd, color="#d62728", alpha=0.15, lw=0,
                        label=f"{own_label}: +- {trace.k_conf:g} sd")
    ax.plot(x, mean, color="#d62728", lw=2.4, label=f"{own_label} mean (the episode's)")
    ax.plot(x, other_mean, color="#1f77b4", lw=2.0, ls="--", label=f"{other_label} mean, same data")
    ax.axvline(trace.best[0], color="black", lw=0.8, ls=":", label=f"p_c* = {trace.best[0]:.3g} {trace.units[0]}")
    lo, hi = np.percentile(trace.J_inst, [1, 99]) if trace.J_inst.size else (0, 1)
    means = np.concatenate([mean, other_mean])
    ymin, ymax = min(lo, means.min()), max(hi, means.max())
    pad = 0.05 * (ymax - ymin if ymax > ymin else 1.0)
    ax.set_ylim(ymin - pad, ymax + pad)
    ax.set_xlim(trace.lower[0], trace.upper[0])
    ax.set_xlabel(_label(trace.names[0], trace.units[0]))
    ax.set_ylabel(_instantaneous(trace))
    note = ""
    if trace.settings.get("average_window"):
        note = f";\nthe filters saw {trace.settings['average_window']:g} s block means"  # a line of its own: fits
    ax.legend(fontsize=8, loc="best", framealpha=0.9)
    fig.suptitle(f"{_inner_title(trace)}:\nmean functions at t_c = {t:.0f} s against the raw index "
                 f"(y axis clipped to 1-99 % of the samples){note}", fontsize=10)
    return fig


def plot_pareto(title, fronts, ylabel):
    """Fig 18 and 22: mean convergence time against mean index per
    convergence threshold, one front per adapter."""
    fig = _figure(8.0, 5.0)
    ax = fig.subplots()
    markers = "os^Dv"
    skipped = []
    for k, (label, rows) in enumerate(fronts.items()):
        pts = [(t, J, thr, conv) for thr, t, J, conv in rows if t is not None]
        skipped += [f"{label} at {thr:g}" for thr, t, _, _ in rows if t is None]
        if not pts:
            continue
        pts.sort()
        ax.plot([p[0] for p in pts], [p[1] for p in pts], marker=markers[k % len(markers)], ms=7, lw=1.5,
                label=label)
        for t, J, thr, conv in pts:
            n_conv = conv.split(" ")
            full = len(n_conv) >= 3 and n_conv[0] == n_conv[2]
            ax.annotate(f"{thr:g}" + ("" if full else f" ({' '.join(n_conv[:3])} converged)"), (t, J),
                        textcoords="offset points", xytext=(5, 5), fontsize=7)
    ax.set_xlabel("mean convergence time (s)")
    if "eq 22" in ylabel and ylabel.endswith(")"):
        ylabel = ylabel[:-1] + ", s); lower is better"
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, title="adapter (point labels: threshold)", title_fontsize=8)
    fig.suptitle(title + (f"\nnot shown (no run converged): {', '.join(skipped)}" if skipped else ""), fontsize=9)
    return fig


def _case_colour(case, k):
    return _CASE_COLOURS.get(case, f"C{k}")


def plot_case_series(cases: list[CaseTrace], signal):
    """Fig 39 (signal "power_factor"), Fig 40 ("v", lateral velocity) and
    Fig 19 ("J_inst": the components of eq 21): the Table 16 designs'
    fixed-parameter episodes against time, one panel per design."""
    if not cases:
        raise FigureError("no Table 16 episodes")
    if signal == "J_inst":
        return _plot_qof_components(cases)
    labels = {"power_factor": "power factor (eq 23, –)", "v": "lateral velocity v, ground y (m/s)"}
    fig = _figure(9.5, 1.9 * len(cases) + 1.1)
    axes = fig.subplots(len(cases), 1, sharex=True, sharey=True, squeeze=False)[:, 0]
    for k, (ax, c) in enumerate(zip(axes, cases)):
        t, s = c.column("time"), c.column(signal)
        ax.axvspan(*c.window, color="#fdd49e", alpha=0.45, lw=0)
        ax.plot(t, s, color=_case_colour(c.case, k), lw=0.9)
        inside = (t > c.window[0]) & (t <= c.window[1])
        stat = (f"mean {np.mean(s[inside]):.3g}" if signal == "power_factor"
                else f"rms {np.sqrt(np.mean(s[inside] ** 2)):.3g} m/s")
        ax.set_title(f"{c.case}: {_case_params(c)}; {stat}", fontsize=8.5, loc="left")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    fig.supylabel(labels.get(signal, signal), fontsize=9)
    titles = {"power_factor": "instantaneous power factor", "v": "lateral (crosswind) velocity"}
    fig.suptitle(f"Table 16 designs: {titles.get(signal, signal)} against time\n"
                 "(shaded: the evaluation window; the mean or rms is taken over it)", fontsize=10)
    return fig


def _case_params(c, with_J=False):
    values = {**c.plant, **c.controller}
    text = ", ".join(f"{n} = {v:.3g}" + ("" if c.units.get(n) in (None, "", "1") else f" {c.units[n]}")
                     for n, v in values.items())
    if with_J and c.J is not None:
        text += f"; J = {c.J:.4g}"
    return text


def _plot_qof_components(cases):
    fig = _figure(9.0, 7.5)
    axes = fig.subplots(4, 1, sharex=True)
    k1, k2, k3 = cases[0].weights
    parts = [(r"zenith $k_1\Phi^2$", lambda c: k1 * c.column("Phi") ** 2),
             (r"yaw $k_2\psi^2$", lambda c: k2 * c.column("psi") ** 2),
             (r"roll $k_3\phi^2$", lambda c: k3 * c.column("phi") ** 2)]
    parts.append((r"$J_\mathrm{inst}$ (eq 21)", lambda c: sum(f(c) for _, f in parts[:3])))
    for ax, (label, f) in zip(axes, parts):
        for k, c in enumerate(cases):
            ax.plot(c.column("time"), f(c), color=_case_colour(c.case, k), lw=0.9,
                    label=f"{c.case}: {_case_params(c, True)}")
        ax.set_ylabel(label + " (–)", fontsize=9)
        ax.axvspan(*cases[0].window, color="#fdd49e", alpha=0.35, lw=0)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=2, fontsize=8, frameon=False)
    fig.suptitle("Table 16 designs: the terms of the instantaneous quality of flight (eq 21) against time\n"
                 "(angles in rad; shaded: the evaluation window)", fontsize=10)
    return fig


def plot_flight_paths(cases: list[CaseTrace]):
    """Fig 24: the flight paths of the Table 16 designs over the evaluation
    window, seen from downstream (y-z) and from above (x-y)."""
    if not cases:
        raise FigureError("no Table 16 episodes")
    fig = _figure(11.0, 4.9)
    ax_yz, ax_xy = fig.subplots(1, 2)
    for k, c in enumerate(cases):
        t = c.column("time")
        inside = (t >= c.window[0]) & (t <= c.window[1])
        x, y, z = (c.column(n)[inside] for n in ("x", "y", "z"))
        colour = _case_colour(c.case, k)
        ax_yz.plot(y, z, color=colour, lw=0.9, label=c.case)
        ax_xy.plot(y, x, color=colour, lw=0.9, label=c.case)
        ax_yz.plot(y[-1:], z[-1:], "o", color=colour, ms=5)
        ax_xy.plot(y[-1:], x[-1:], "o", color=colour, ms=5)
    ax_yz.set_xlabel("y, ground lateral (m)")
    ax_yz.set_ylabel("z, altitude (m)")
    ax_yz.set_title("seen from downstream (y-z)", fontsize=9)
    ax_xy.set_xlabel("y, ground lateral (m)")
    ax_xy.set_ylabel("x, downstream (m)")
    ax_xy.set_title("seen from above (x-y)", fontsize=9)
    for ax in (ax_yz, ax_xy):
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    handles, labels = ax_xy.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=4, fontsize=8, frameon=False)
    w = cases[0].window
    fig.suptitle(f"Table 16 designs: flight paths of the centre of mass over the evaluation window "
                 f"[{w[0]:g}, {w[1]:g}] s (dot: the end), lab scale", fontsize=10)
    return fig


def plot_attitude(cases: list[CaseTrace], seconds=30.0):
    """Fig 25: roll and heading of the Table 16 designs over the last
    ``seconds`` of the evaluation window."""
    if not cases:
        raise FigureError("no Table 16 episodes")
    fig = _figure(9.0, 5.2)
    ax_phi, ax_psi = fig.subplots(2, 1, sharex=True)
    for k, c in enumerate(cases):
        t = c.column("time")
        inside = (t >= c.window[1] - seconds) & (t <= c.window[1])
        colour = _case_colour(c.case, k)
        ax_phi.plot(t[inside], np.degrees(c.column("phi")[inside]), color=colour, lw=1.0, label=c.case)
        ax_psi.plot(t[inside], np.degrees(c.column("psi")[inside]), color=colour, lw=1.0, label=c.case)
    ax_phi.set_ylabel(r"roll $\phi$ (deg)")
    ax_psi.set_ylabel(r"heading (yaw) $\psi$ (deg)")
    ax_psi.set_xlabel("time (s)")
    for ax in (ax_phi, ax_psi):
        ax.grid(alpha=0.3)
    handles, labels = ax_phi.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=4, fontsize=8, frameon=False)
    fig.suptitle(f"Table 16 designs: roll and heading over the last {seconds:g} s of the evaluation window",
                 fontsize=10)
    return fig


def plot_traces(cases: list[CaseTrace], confirmation: CaseTrace | None = None):
    """Every plant input and output against time, one row per signal: the
    confirmation episode (left) and the Table 16 episodes overlaid (right),
    each with its evaluation window shaded.  Any case; values as the trace
    holds them (the plant's internal units)."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    columns = ([("confirmation", [confirmation])] if confirmation is not None else []) + \
        ([("table16", list(cases))] if cases else [])
    if not columns:
        raise FigureError("no traced episode")
    first = columns[0][1][0]
    roles = [("input", n) for n in first.inputs] + [("output", n) for n in first.outputs]
    if not roles:
        raise FigureError("the traces hold no plant input or output")
    fig = _figure(5.4 * len(columns) + 1.2, 1.7 * len(roles) + 1.9)
    axes = fig.subplots(len(roles), len(columns), sharex="col", sharey="row", squeeze=False)
    handles = []
    for j, (what, traces) in enumerate(columns):
        for i, (role, name) in enumerate(roles):
            ax = axes[i, j]
            ax.axvspan(*traces[0].window, color="#fdd49e", alpha=0.45, lw=0)
            for k, c in enumerate(traces):
                if name in c.names and c.trace.size:
                    colour = "#2ca02c" if what == "confirmation" else _case_colour(c.case, k)
                    ax.plot(c.column("time"), c.column(name), color=colour, lw=0.9)
            ax.grid(alpha=0.3)
            if j == 0:
                ax.set_ylabel(f"{role}\n" + _label(name, first.signal_units.get(name)), fontsize=9)
        axes[-1, j].set_xlabel("time (s)")
        if what == "confirmation":
            c = traces[0]
            axes[0, j].set_title(c.case + (f", J = {c.J:.4g}" if c.J is not None else ""), fontsize=9)
        else:
            axes[0, j].set_title("Table 16 designs at fixed parameters", fontsize=9)
        colours = ["#2ca02c"] if what == "confirmation" else [_case_colour(c.case, k) for k, c in enumerate(traces)]
        handles += [Line2D([], [], color=colour, lw=1.5, label=f"{c.case}: {_case_params(c, with_J=True)}")
                    for colour, c in zip(colours, traces)]
    handles.append(Patch(color="#fdd49e", alpha=0.6, label="evaluation window (J is taken over it)"))
    fig.legend(handles=handles, loc="outside lower center", ncols=2 if len(columns) > 1 else 1, fontsize=8,
               frameon=False)
    fig.suptitle("Plant inputs and outputs against time", fontsize=10)
    return fig


# =========================================================================== all of them

@dataclass
class FigureInfo:
    """A rendered figure: its file, caption and the dissertation figure it reproduces."""

    key: str
    title: str
    caption: str
    reproduces: str
    path: pathlib.Path


def default_pareto(run: StudyRun):
    """bench/pareto.py's output for a stationary study: RUN_DIR/pareto.md, else
    the recorded fronts codesign ships (docs/studies/d_pareto of the
    repository, :func:`codesign.bundled.recorded_pareto`); None when neither exists."""
    local = run.run_dir / "pareto.md"
    if local.is_file():
        return local
    if run.scenario is not None and run.scenario.mode == "stationary":
        return recorded_pareto()
    return None


def _draw_traces(run, inner, cases, save, attempt, say):
    """The inputs-and-outputs figure of a study that does not fly the BAT (whose flights have figures of their
    own): the confirmation episode (from the inner-loop rerun when there is one) and the Table 16 episodes."""
    confirmation = None
    if run.episodes_of("confirm"):
        if inner is None or inner.role != "confirm":
            say("rerunning the confirmation episode with a trace")
        confirmation = attempt("confirmation trace", lambda: confirmation_trace(run, inner))
    if confirmation is None and not cases:
        return
    parts = ["Every plant input and output the episodes exchange with the FMU (the scenario's names; values in "
             "the plant's internal units, SI unless a unit is typed) against time, one row per signal."]
    if confirmation is not None:
        what = ("the batch episode of the design the study kept (it beat the confirmation at the perceived "
                "optimum)" if kept_batch_design(run) else "the confirmation episode at the final design")
        parts.append(("Left" if cases else "The episode") + f": {what}.")
    if cases:
        parts.append(("Right" if confirmation is not None else "The episodes")
                     + ": the Table 16 designs at fixed parameters, overlaid.")
    parts.append("Orange: the evaluation window over which J is taken.")
    attempt("traces", lambda: save("trace", plot_traces(cases or [], confirmation),
                                   "Plant inputs and outputs against time", " ".join(parts), ""))


def render_figures(run: StudyRun, out_dir, rerun=True, pareto=None, say=None) -> list[FigureInfo]:
    """Draws every figure this run supports into out_dir (PNG) and returns
    them in report order.  What cannot be drawn is added to run.notes.

    Parameters
    ----------
    run : codesign.rundir.StudyRun
    out_dir : path
    rerun : bool
        Rerun the confirmation and Table 16 episodes with traces (a few
        seconds to a minute); False draws only what the store holds.
    pareto : path or None
        bench/pareto.py's pareto.md (or its folder); default
        :func:`default_pareto`.
    say : callable(str) or None
        Progress messages.
    """
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    say = say or (lambda text: None)
    figures = []
    scenario = run.scenario

    def save(key, fig, title, caption, reproduces):
        path = out_dir / f"{key}.png"
        fig.savefig(path, dpi=FIGURE_DPI)
        figures.append(FigureInfo(key, title, caption, reproduces, path))

    def attempt(what, fn):
        try:
            return fn()
        except (FigureError, ReplayError) as exc:
            run.notes.append(f"{what}: {exc}")
        except Exception as exc:  # a figure must not cost the report
            log.exception("%s failed", what)
            run.notes.append(f"{what}: failed ({type(exc).__name__}: {exc})")
        return None

    if scenario is not None and scenario.outer is not None and run.rows:
        say("replaying the outer loop from the store")

        def outer():
            its = replay_outer(run)
            d = len(scenario.design.names)
            sl = " (a slice through the perceived optimum over the first two design variables)" if d > 2 else ""
            save("response_surface", plot_response_surfaces(its, scenario), "Outer response surface per iteration",
                 f"The {scenario.outer.strategy} response surface (the predicted "
                 f"{objective_label(scenario, short=True)}) over the plant design space{sl} after each iteration, "
                 "rebuilt by replaying the stored episodes. Hatched grey: "
                 "candidates rejected so far (the reduced space is the coloured part, outlined); red circles: the "
                 "iteration's episodes; black crosses: failed episodes; grey dots: earlier iterations; open "
                 "diamonds: the batch proposed next; star: the perceived optimum p*; black dashes, once an episode "
                 "has failed: the learned failure boundary, where the classifier's P(success) is 0.5. Bright "
                 "colours are better.",
                 "Fig 30, 33, 35, 36, 38")
        attempt("response surfaces", outer)
    trace = None
    if rerun and run.can_rerun and scenario is not None and scenario.adapter is not None:
        record = inner_record(run) if scenario.design is not None else None
        if record is not None:
            say(f"rerunning the {record.role} episode with a trace ({record.simulated_seconds:.0f} s simulated)")
        trace = attempt("inner-loop traces", lambda: trace_inner(run, record))
        if trace is not None and not trace.reproduced:
            run.notes.append(f"the rerun {trace.role} episode gives J = {trace.J}, the store {trace.stored_J}: "
                             "the inner-loop figures show the rerun")
    if trace is not None:
        d = len(trace.names)
        ref = "Fig 16" if d == 1 else "Fig 20, 26"
        attempt("inner exploration", lambda: save(
            "inner_exploration", plot_inner_exploration(trace), "Inner-loop exploration",
            f"The controller parameters commanded during the {_inner_title(trace)}, coloured by time (s); green: "
            "the extent of the adapter's reduced space over time; grey: the warm-up at the initial values; orange: "
            "the evaluation window at the converged parameters (eq 51)." + (
                " Left: the path through the controller space over the rejected part of the final reduced space "
                "(hatched)." if d == 2 else ""), ref))
        attempt("inner surfaces", lambda: save(
            "inner_surfaces", plot_inner_surfaces(trace), "Reduced controller space at chosen times",
            "The adapter's mean function of the instantaneous index "
            f"({_instantaneous(trace, plain=True)}) over its reduced space at four times of the "
            "adaptation (the last at the freeze time t_c); rejected parameters hatched (2D) or dotted (1D).",
            "Fig 21, 28"))
        if d == 1 and trace.kind == "rgp":
            attempt("RGP-C against RGP", lambda: save(
                "rgp_vs_rgpc", plot_rgp_comparison(trace), "RGP-C and plain RGP mean functions",
                "The raw instantaneous index the adapter received, the episode's own mean function with its "
                "confidence band, and the other noise model's mean fitted to the same observations (RGP-C models "
                "the perturbation's colored noise, eqs 69-79; plain RGP treats it as white, eqs 66-68).",
                "Fig 17"))
        else:
            run.notes.append("Fig 17 (RGP-C against RGP) is drawn for a one-parameter RGP inner loop only; this "
                             f"run's inner loop is {trace.kind} over {', '.join(trace.names)}")
    pareto = pareto if pareto is not None else default_pareto(run)
    if pareto is not None:
        attempt("Pareto fronts", lambda: save(
            "pareto", plot_pareto(*read_pareto(pareto)), "Pareto fronts: extremum seeking against RGP-C",
            f"Mean convergence time against the mean index over several plants, one point per convergence "
            f"threshold (labels; eps_ES for extremum seeking, eps_R of eq 84 for RGP-C), from {pareto} "
            "(bench/pareto.py), not from this run.", "Fig 18, 22"))
    cases = None
    if rerun and run.can_rerun and (run.result or {}).get("table16"):
        say("rerunning the Table 16 episodes with traces")
        cases = attempt("Table 16 traces", lambda: trace_comparison(run))
        if cases:
            bad = [c.case for c in cases if not c.reproduced]
            if bad:
                run.notes.append(f"the rerun Table 16 episodes differ from the store for: {', '.join(bad)}")
    if scenario is None or scenario.control.case != "bat_flight":
        if rerun and run.can_rerun:
            _draw_traces(run, trace, cases, save, attempt, say)
        return figures
    if cases:
        if scenario.objective == "power_factor":
            attempt("power factor", lambda: save(
                "table16_power_factor", plot_case_series(cases, "power_factor"), "Power factor of the Table 16 designs",
                "The instantaneous power factor (|v_app| / |v_w|)^3 (eq 23) of each Table 16 design at fixed "
                "parameters; its mean over the evaluation window (orange) is J (eq 24).", "Fig 39"))
            attempt("lateral velocity", lambda: save(
                "table16_lateral_velocity", plot_case_series(cases, "v"), "Lateral velocity of the Table 16 designs",
                "The ground-frame lateral (crosswind) velocity v of the centre of mass, m/s, of each Table 16 "
                "design; efficient crosswind flight is fast.", "Fig 40, 27"))
        elif scenario.objective == "quality_of_flight":
            attempt("quality of flight", lambda: save(
                "table16_quality_of_flight", plot_case_series(cases, "J_inst"),
                "Quality of flight of the Table 16 designs",
                "The weighted squared zenith, yaw and roll angles (rad^2 times the weights of eq 21) and their "
                "sum J_inst for each Table 16 design; J (eq 22) integrates J_inst over the evaluation window "
                "(orange).", "Fig 19, 23"))
        attempt("flight paths", lambda: save(
            "table16_flight_paths", plot_flight_paths(cases), "Flight paths of the Table 16 designs",
            "The path of the centre of mass over the evaluation window, in metres at lab scale: seen from "
            "downstream (y-z) and from above (x-y).", "Fig 24"))
        attempt("attitude", lambda: save(
            "table16_attitude", plot_attitude(cases), "Roll and heading of the Table 16 designs",
            "Body roll phi and yaw psi (deg) over the last 30 s of the evaluation window.", "Fig 25"))
    return figures
