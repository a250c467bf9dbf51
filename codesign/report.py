"""`codesign report RUN_DIR`: a self-contained HTML report of a study.

RUN_DIR/report.html holds the scenario as run, the final design, the
per-iteration table (Tables 9-15), the Table 16 comparison and the figures of
:mod:`codesign.figures` (also written to RUN_DIR/figures/*.png), embedded as
base64 PNGs with inline CSS: one file, no network, opens anywhere.
See docs/report.md.
"""
from __future__ import annotations

import base64
import html
import logging
import math
import pathlib
import time

from . import __version__
from .declared import EXTERNAL
from .figures import FigureInfo, render_figures
from .rundir import StudyRun, load_run

__all__ = ["write_report", "build_html", "REPORT_NAME"]

log = logging.getLogger(__name__)

REPORT_NAME = "report.html"

_CSS = """
:root { color-scheme: light; }
body { font: 15px/1.45 system-ui, -apple-system, "Segoe UI", Roboto, "DejaVu Sans", sans-serif; color: #1d1d1f;
       margin: 0; background: #f6f6f4; }
main { max-width: 1180px; margin: 0 auto; padding: 24px 28px 60px; background: #fff; }
h1 { font-size: 1.7em; margin: 0 0 4px; }
h2 { font-size: 1.25em; margin: 34px 0 10px; border-bottom: 2px solid #e4e4e0; padding-bottom: 4px; }
.sub { color: #555; margin: 0 0 14px; }
.status { display: inline-block; padding: 2px 10px; border-radius: 10px; font-weight: 600; font-size: .9em; }
.status.done { background: #dff3e2; color: #1c6b2a; }
.status.stopped, .status.unconfirmed, .status.running { background: #fde8d4; color: #8a4a0b; }
nav { font-size: .92em; margin: 10px 0 4px; }
nav a { margin-right: 14px; color: #0b5cad; text-decoration: none; }
table { border-collapse: collapse; margin: 8px 0 6px; font-size: .92em; }
th, td { border: 1px solid #d8d8d4; padding: 4px 9px; text-align: right; vertical-align: top; }
th { background: #f0f0ec; font-weight: 600; }
td.l, th.l { text-align: left; }
tr.best td { background: #fff8d6; font-weight: 600; }
caption { caption-side: bottom; text-align: left; color: #555; font-size: .88em; padding-top: 4px; }
figure { margin: 22px 0 30px; }
figure img { max-width: 100%; height: auto; border: 1px solid #e4e4e0; }
figcaption { font-size: .92em; color: #333; margin-top: 6px; max-width: 980px; }
figcaption .ref { color: #777; }
pre { background: #f4f4f1; border: 1px solid #e4e4e0; padding: 10px 12px; overflow-x: auto; font-size: .85em; }
ul.notes li { margin: 3px 0; color: #6a4a00; }
p.note { color: #6a4a00; }
dl.facts { display: grid; grid-template-columns: max-content auto; gap: 2px 16px; font-size: .92em; }
dl.facts dt { color: #555; }
dl.facts dd { margin: 0; }
"""

# After loading: every embedded figure must have decoded (a console error otherwise).
_CHECK = """
window.addEventListener("load", function () {
  for (const img of document.images) {
    if (!img.complete || img.naturalWidth === 0) console.error("figure did not decode: " + img.alt);
  }
});
"""


def write_report(run_dir, rerun=True, pareto=None, open_browser=False, say=None) -> pathlib.Path:
    """Writes RUN_DIR/report.html (and RUN_DIR/figures/*.png); returns its path.

    Parameters
    ----------
    run_dir : path
        A study's run directory (study.sqlite, result.json when finished).
    rerun : bool
        Rerun the confirmation and Table 16 episodes with traces for the
        inner-loop and time-series figures (deterministic; seconds to a
        minute); False: only what the store holds.
    pareto : path or None
        bench/pareto.py's pareto.md or folder (default: see
        :func:`codesign.figures.default_pareto`).
    open_browser : bool
        Open the report with the system browser afterwards.
    say : callable(str) or None
        Progress messages.
    """
    run = load_run(run_dir)
    run.close()  # the report is drawn from what it read
    figures = render_figures(run, run.run_dir / "figures", rerun=rerun, pareto=pareto, say=say)
    if not rerun:
        run.notes.append("episodes were not rerun (--no-rerun): the inner-loop and time-series figures are left out")
    path = run.run_dir / REPORT_NAME
    tmp = path.with_suffix(".html.tmp")
    tmp.write_text(build_html(run, figures), encoding="utf-8")
    tmp.replace(path)
    if open_browser:
        import webbrowser

        if not webbrowser.open(path.resolve().as_uri()):
            log.warning("no browser could be started; open %s by hand", path)
    return path


# =========================================================================== HTML

def _e(value) -> str:
    return html.escape(str(value), quote=True)


def _num(value, digits=5) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    if isinstance(value, (int, float)):
        return f"{value:.{digits}g}"
    return _e(value)


def _unit(unit) -> str:
    return "\u2013" if unit in (None, "", "1") else unit


def _table(head, rows, table_id=None, caption=None, left=1, row_classes=None):
    out = [f'<table{f" id={chr(34)}{table_id}{chr(34)}" if table_id else ""}>']
    if caption:
        out.append(f"<caption>{caption}</caption>")
    out.append("<thead><tr>" + "".join(f'<th class="l">{h}</th>' if i < left else f"<th>{h}</th>"
                                       for i, h in enumerate(head)) + "</tr></thead><tbody>")
    for k, row in enumerate(rows):
        cls = f' class="{row_classes[k]}"' if row_classes and row_classes[k] else ""
        out.append(f"<tr{cls}>" + "".join(f'<td class="l">{c}</td>' if i < left else f"<td>{c}</td>"
                                          for i, c in enumerate(row)) + "</tr>")
    out.append("</tbody></table>")
    return "\n".join(out)


def _controller_unit(run, name):
    spec = run.scenario.controller_specs.get(name) if run.scenario is not None else None
    return spec.unit if spec is not None else ""


def _design_units(run):
    result = run.result or {}
    units = {n: v.get("unit") for n, v in result.get("design_variables", {}).items()}
    if not units and run.scenario is not None and run.scenario.design is not None:
        units = {n: u[0] for n, u in zip(run.scenario.design.names, run.scenario.design.units)}
    return units


def _objective_name(run):
    result = run.result or {}
    if run.scenario is not None:
        return run.scenario.index_description()
    objective = result.get("objective") or {}
    better = {"min": "; lower is better", "max": "; higher is better"}.get(objective.get("sense"), "")
    return f"J ({objective.get('kind', '?')}){better}"


def _final_design(run):
    """The final design table: the best plant and controller with units and ranges, and J."""
    result = run.result or {}
    best = result.get("best")
    units = _design_units(run)
    ranges = {n: (v.get("lower"), v.get("upper")) for n, v in result.get("design_variables", {}).items()}
    rows = []
    note = ""
    if best:
        plant, controller = best.get("plant", {}), best.get("controller", {})
    elif run.rows:
        last = run.rows[-1]
        plant, controller = last["best_design"], last.get("controller", {})
        note = (f"The study has not finished ({_e(result.get('status', 'running'))}): the perceived optimum after "
                f"iteration {last['iteration']}.")
    else:
        return "<p>No iteration has finished yet: there is no design to show.</p>"
    inner = {}
    spec = run.scenario.adapter if run.scenario is not None else None
    if spec is not None:
        for n, lo, hi in zip(spec.names, spec.lower, spec.upper):
            f = run.scenario.controller_specs[n].factor
            inner[n] = (lo / f, hi / f)
    for n, v in plant.items():
        lo, hi = ranges.get(n, (None, None))
        kind = "plant" if (result.get("design_variables", {}).get(n, {}).get("kind", "plant") == "plant") \
            else "controller (outer loop)"
        rows.append([f"<code>{_e(n)}</code>", kind, _num(v), _e(_unit(units.get(n))),
                     f"[{_num(lo, 4)}, {_num(hi, 4)}]" if lo is not None else ""])
    for n, v in controller.items():
        lo, hi = inner.get(n, ranges.get(n, (None, None)))
        how = f"controller (adapted by {spec.kind})" if n in inner else "controller"
        rows.append([f"<code>{_e(n)}</code>", how, _num(v), _e(_unit(_controller_unit(run, n))),
                     f"[{_num(lo, 4)}, {_num(hi, 4)}]" if lo is not None else ""])
    table = _table(["parameter", "kind", "value", "unit", "searched range"], rows, table_id="final-design", left=2)
    facts = []
    if best:
        ep = best.get("objective_episode")
        if best.get("objective") is not None:
            where = (f" (fixed-parameter episode of {ep['duration']:g} s, window [{ep['window'][0]:g}, "
                     f"{ep['window'][1]:g}] s)" if ep else "")
            facts.append(("J at the final design", _num(best["objective"], 6) + _e(where)))
        confirm = best.get("confirm")
        if confirm:
            conv = confirm.get("convergence_time")
            facts.append(("confirmation episode (adaptive)",
                          f"{_e(confirm['status'])}, J = {_num(confirm.get('J'), 6)}"
                          + (f", converged at t = {conv:.1f} s" if conv is not None else "")
                          + (f": {_e(confirm['reason'])}" if confirm.get("reason") else "")))
        refine = best.get("refine")
        if refine:  # outer.refine: the confirmed controller and its grid neighbours at fixed parameters
            flown = "; ".join(", ".join(f"{_e(k)} = {_num(v, 4)}" for k, v in row["controller"].items())
                              + (f": J = {_num(row['J'], 6)}" if row["J"] is not None else
                                 f": failed ({_e(row['reason'])})") + (" (kept)" if row["kept"] else "")
                              for row in refine)
            facts.append(("refinement (fixed parameters)", flown))
        if best.get("predicted_J") is not None:
            facts.append(("predicted J^ (response surface)", _num(best["predicted_J"], 6)))
        perceived = best.get("perceived_optimum")
        if perceived:  # the study kept its best batch design: say what it gave way to
            where = ", ".join(f"{_e(k)} = {_num(v)}" for k, v in perceived["design"].items())
            facts.append(("perceived optimum (not kept)",
                          f"{where}: predicted J^ = {_num(perceived.get('predicted_J'), 6)}, its confirmation "
                          f"J = {_num(perceived['confirm'].get('J'), 6)}, worse than this batch design's"))
    elif run.rows:
        facts.append(("predicted J^ (response surface)",
                      f"{_num(run.rows[-1]['predicted_J'], 6)} +- {_num(run.rows[-1]['predicted_sd'], 3)}"))
    facts.append(("index", _e(_objective_name(run))))
    dl = "<dl class=\"facts\">" + "".join(f"<dt>{k}</dt><dd>{v}</dd>" for k, v in facts) + "</dl>"
    return (f"<p>{note}</p>" if note else "") + table + dl


def _iterations(run):
    rows = (run.result or {}).get("iterations") or run.rows
    if not rows:
        return "<p>No iteration has finished.</p>"
    units = _design_units(run)
    design = list(rows[0]["best_design"])
    controller = list(rows[0].get("controller", {}))
    head = (["iteration"] + [f"{_e(n)}* ({_e(_unit(units.get(n)))})" for n in design]
            + [f"{_e(n)}* ({_e(_unit(_controller_unit(run, n)))})" for n in controller]
            + ["J^ predicted", "sd of J^", "% reduction", "flatness (%)", "episodes ok", "failed"])
    feasibility = [(row.get("model") or {}).get("feasibility") for row in rows]
    if any(feasibility):  # the failure classifier of the outer loop (docs/outer.md)
        head += ["P(success) at p*", "rejected as infeasible"]
    body = []
    for row, feas in zip(rows, feasibility):
        body.append([str(row["iteration"]), *[_num(row["best_design"][n], 4) for n in design],
                     *[_num(row.get("controller", {}).get(n), 4) for n in controller],
                     _num(row["predicted_J"]), _num(row["predicted_sd"], 3), f"{row['reduced_percent']:.2f}",
                     _num(row.get("flatness_percent"), 3), str(row.get("episodes_ok", "")),
                     str(row.get("episodes_failed", ""))])
        if any(feasibility):
            body[-1] += ([_num(feas["probability_at_optimum"], 3), str(feas["rejected_infeasible"])] if feas
                         else ["", ""])
    caption = ("The perceived optimum p* after each iteration, the converged controller of the episode nearest "
               "to it, the response surface's prediction there and the cumulative share of the candidate set "
               "rejected (the dissertation's Tables 9-15). J: " + _e(_objective_name(run)) + "."
               + (" Once an episode has failed, the outer loop's classifier gives the probability that p* "
                  "succeeds and the candidates rejected in that iteration for a probability of success below "
                  f"{next(f for f in feasibility if f)['infeasible_below']:g}." if any(feasibility) else ""))
    return _table(head, body, table_id="iterations-table", caption=caption)


def _table16(run):
    table = (run.result or {}).get("table16")
    if not table:
        return None
    plant_names = list(table[0]["plant"])
    ctrl_names = list(table[0]["controller"])
    units = _design_units(run)
    nominal = next((r["J"] for r in table if r["case"] == "nominal system"), None)
    head = (["case"] + [f"{_e(n)} ({_e(_unit(units.get(n)))})" for n in plant_names]
            + [f"{_e(n)} ({_e(_unit(_controller_unit(run, n)))})" for n in ctrl_names] + ["J", "J vs nominal system"])
    body, classes = [], []
    for row in table:
        J = row.get("J")
        change = ""
        if row["case"] == "nominal system":
            change = "reference"
        elif J is not None and nominal:
            change = f"{100.0 * (J - nominal) / abs(nominal):+.1f} %"
        body.append([_e(row["case"]), *[_num(row["plant"][n], 4) for n in plant_names],
                     *[_num(row["controller"][n], 4) for n in ctrl_names],
                     _num(J, 5) if J is not None else f"failed: {_e(row.get('reason', ''))}", change])
    minimise = (run.result or {}).get("objective", {}).get("sense") == "min"
    flown = [r for r in table if r.get("J") is not None]
    top = (min if minimise else max)(flown, key=lambda r: r["J"]) if flown else None
    classes = ["best" if row is top else "" for row in table]
    caption = ("Each design run at fixed parameters for the adaptive episodes' warm-up plus evaluation window "
               "(the dissertation's Table 16). J: " + _e(_objective_name(run))
               + f"; a {'negative' if minimise else 'positive'} change is better; the best row is marked.")
    html = _table(head, body, table_id="table16-table", caption=caption, row_classes=classes)
    if top is not None and top["case"] != "optimal system":
        # the study's own explanation (kept nominal controller, or a row that beats its design)
        why = [w for w in (run.result or {}).get("warnings", ()) if "Table 16" in w]
        html += ('\n<p class="note" id="table16-note">The optimal system is not the best row: '
                 + _e(why[0] if why else f"the {top['case']} has the best J") + ".</p>")
    return html


def _figure_html(number, info: FigureInfo):
    data = base64.b64encode(pathlib.Path(info.path).read_bytes()).decode("ascii")
    return (f'<figure id="fig-{_e(info.key)}"><img src="data:image/png;base64,{data}" alt="{_e(info.title)}">'
            f"<figcaption><b>Figure {number}. {_e(info.title)}.</b> {_e(info.caption)}"
            + (f' <span class="ref">(Reproduces the dissertation\'s {_e(info.reproduces)}.)</span>'
               if info.reproduces else "") + "</figcaption></figure>")


def _facts(run):
    result = run.result or {}
    meta = run.meta
    items = [("status", _e(result.get("status", meta.get("status", "running"))) +
              (f": {_e(result.get('reason', ''))}" if result.get("reason") else ""))]
    strat = result.get("strategy") or {}
    if run.scenario is not None:
        s = run.scenario
        items.append(("setup", _e(s.case_title())))
        if s.outer is not None:
            items.append(("outer loop", f"{_e(s.outer.strategy)}, {s.outer.iterations} iterations of "
                                        f"{s.outer.batch_size}, seed {_e(s.outer.seed)}"))
        if s.adapter is not None:
            items.append(("inner loop", f"{_e(s.adapter.kind)} over {_e(', '.join(s.adapter.names))}, "
                                        f"warm-up {s.adapter.warmup:g} s, evaluation {s.adapter.eval_seconds:g} s"))
    elif strat:
        items.append(("strategies", _e(f"outer {strat.get('outer')}, inner {strat.get('inner')}")))
    eps = result.get("episodes")
    if eps:
        items.append(("episodes", f"{eps['episodes']} ({eps['ok']} ok, {eps['failed']} failed, "
                                  f"{eps['error'] + eps['crashed']} crashed)"))
    else:
        items.append(("episodes", str(len(run.episodes)) + " stored"))
    if result.get("simulated_seconds") is not None:
        items.append(("simulated", f"{result['simulated_seconds']:.0f} s"))
    if result.get("wall_seconds") is not None:
        wall = f"{result['wall_seconds']:.0f} s for the study"
        if result.get("episode_wall_seconds") is not None:
            wall += f", {result['episode_wall_seconds']:.0f} s inside episodes (summed over the workers)"
        items.append(("wall time", wall))
    if meta.get("fmu_sha256") is None and meta.get("fmu") == EXTERNAL:  # no FMU: declared in the scenario
        items.append(("plant", "external: declared in the scenario, its episodes run on the rig"))
    else:
        sha = str(meta.get("fmu_sha256"))[:12]
        items.append(("FMU", _e(result.get("fmu", meta.get("fmu", ""))) + f" (sha256 {_e(sha)})"))
    items.append(("scenario file", _e(meta.get("scenario_source", ""))))
    if meta.get("started"):
        items.append(("started", time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(meta["started"]))))
    if result.get("finished"):
        items.append(("finished", _e(result["finished"])))
    items.append(("codesign", _e(f"{meta.get('codesign_version', '?')} (report by {__version__})")))
    return "<dl class=\"facts\">" + "".join(f"<dt>{k}</dt><dd>{v}</dd>" for k, v in items) + "</dl>"


def build_html(run: StudyRun, figures: list[FigureInfo]) -> str:
    """The report as one HTML document (figures embedded)."""
    result = run.result or {}
    name = result.get("name") or (run.scenario.name if run.scenario is not None else run.run_dir.name)
    status = result.get("status", run.meta.get("status", "running"))
    table16 = _table16(run)
    sections = [("final", "Final design", _final_design(run)),
                ("iterations", "Per-iteration table", _iterations(run))]
    if table16:
        sections.append(("table16", "Table 16: co-design against plant-only and controller-only optimisation",
                         table16))
    if figures:
        sections.append(("figures", "Figures", "\n".join(_figure_html(k + 1, f) for k, f in enumerate(figures))))
    if run.notes:
        sections.append(("notes", "Notes", "<ul class=\"notes\">" + "".join(f"<li>{_e(n)}</li>" for n in run.notes)
                         + "</ul>"))
    sections.append(("scenario", "Scenario as run",
                     f"<p class=\"sub\">{_e(run.meta.get('scenario_source', ''))}"
                     + (f"; overrides: {_e(run.meta.get('overrides'))}" if (run.meta.get("overrides") or {}).get(
                         "assignments") or (run.meta.get("overrides") or {}).get("mode") else "")
                     + f"</p><pre>{_e(run.meta.get('scenario_text', ''))}</pre>"))
    sections.append(("run", "Run", _facts(run)))
    nav = "<nav>" + "".join(f'<a href="#{sid}">{_e(title.split(":")[0])}</a>' for sid, title, _ in sections) + "</nav>"
    body = "\n".join(f'<section id="{sid}"><h2>{_e(title)}</h2>\n{content}\n</section>'
                     for sid, title, content in sections)
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>codesign report: {_e(name)}</title>
<style>{_CSS}</style>
</head>
<body>
<main>
<h1>{_e(name)}</h1>
<p class="sub"><span class="status {_e(status)}">{_e(status)}</span> &nbsp;nested co-design study, run directory
<code>{_e(run.run_dir.resolve())}</code></p>
{nav}
{body}
</main>
<script>{_CHECK}</script>
</body>
</html>
"""
