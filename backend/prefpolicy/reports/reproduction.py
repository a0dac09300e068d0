"""Files written by ``prefpolicy reproduce``: the runs, the best policies, Figure 1, a summary."""

from __future__ import annotations

import csv
import json
from collections.abc import Mapping, Sequence
from pathlib import Path

from ..core.study.experiment import (
    CURED,
    RunResult,
    curves,
    mean_band,
    outcomes,
    reference_method,
    summary_rows,
)
from .charts import figure1, method_name


def write_runs_csv(results: Sequence[RunResult], path: Path, per: str = "call") -> None:
    """One row per run and expert call (``per="call"``: runs.csv) or per click
    (``per="click"``: clicks.csv, from 0 clicks) with the recommendation's true score."""
    column, first = ("calls", 1) if per == "call" else ("clicks", 0)
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["method", "run", column, "best_score"])
        for res in results:
            scores = res.best_scores if per == "call" else res.click_scores
            for k, score in enumerate(scores):
                writer.writerow([res.method, res.run, k + first, repr(float(score))])


def write_best_policies(results: Sequence[RunResult], path: Path) -> None:
    data: dict[str, list] = {}
    for res in results:
        data.setdefault(res.method, []).append({
            "run": res.run, "params": res.best_params.tolist(),
            "score": float(res.best_scores[-1]), "comparisons": res.n_comparisons,
        })
    path.write_text(json.dumps(data, indent=1))


def write_figure(results: Sequence[RunResult], path: Path,
                 references: Mapping[str, float] | None = None) -> None:
    by_method = curves(results)
    bands = {m: mean_band(v) for m, v in by_method.items()}
    fig = figure1(bands, {m: v.shape[0] for m, v in by_method.items()},
                  references=dict(references or {}))
    fig.write_html(path, include_plotlyjs=True)


def _table(head: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    return ["| " + " | ".join(head) + " |", "|" + "---|" * len(head),
            *("| " + " | ".join(row) + " |" for row in rows)]


def generalisation_markdown(report: Mapping) -> list[str]:
    """The held-out table: each method's recommended policies, and the constant dose."""
    methods, constant = report["methods"], report["constant"]
    lines = ["", f"## Generalisation: the recommended policy on {report['patients']} held-out "
             "patients", "", f"Trained on {report['training']}; the held-out patients are drawn "
             "from M0, W0 ~ U(0, 2), never trained on.  Per method, the mean over runs of the "
             "cohort's mean score, of its worst fifth's mean (CVaR 20%) and of its worst "
             "patient's score (± their standard deviation over runs); lower is better.", ""]
    rows = [[method_name(m), f"{r['mean']:.3f} ± {r['mean_sd']:.3f}",
             f"{r['tail']:.3f} ± {r['tail_sd']:.3f}",
             f"{r['worst']:.3f} ± {r['worst_sd']:.3f}", f"{r['best_run_mean']:.3f}"]
            for m, r in methods.items()]
    rows += [[f"constant dose {constant['dose']:g}", f"{constant['mean']:.3f}",
              f"{constant['tail']:.3f}", f"{constant['worst']:.3f}", "—"]]
    found = report.get("anchors")
    notes = []
    if found:
        for name, anchor in (("best constant dose", found["constant"]),
                             ("best open-loop schedule", found["schedule"])):
            label = f"{name} ({anchor['dose']:.3f})" if "dose" in anchor else name
            rows.append([label, f"{anchor['mean']:.3f}", f"{anchor['tail']:.3f}",
                         f"{anchor['worst']:.3f}", "—"])
            notes.append(f"- {name}: {anchor['how']}, for the {found['criterion']} criterion "
                         f"({anchor['seconds']:.1f} s); training score {anchor['training']:.3f}"
                         f"; doses {', '.join(f'{d:.2f}' for d in anchor['doses'])}.")
    table = _table(["policy", "mean score", "worst fifth", "worst patient", "best run's mean"],
                   rows)
    if notes:
        table += ["", "The anchors need no expert: each is found by optimising the true "
                  "score directly, on training patients of the same distribution (a stream of "
                  "their own), then scored on the held-out ones.", "", *notes]
    return lines + table


def summary_markdown(results: Sequence[RunResult], meta: Mapping,
                     references: Mapping[str, float] | None = None,
                     generalisation: Mapping | None = None) -> str:
    rows = summary_rows(results)
    methods = list(curves(results))
    reference = reference_method(results)
    tests = [k for k in rows[0] if k.startswith("p(")] if rows else []
    lines = ["# Figure 1: best score vs expert calls", ""]
    lines += [f"- {key}: {value}" for key, value in meta.items()]
    lines += [f"- {label}: {value:.3f}" for label, value in (references or {}).items()]
    lines += ["", "Mean score of the recommended policy (lower is better); p-values of "
              f"one-sided Mann–Whitney tests that {method_name(reference)}'s scores are lower.",
              ""]
    lines += _table(["calls"] + [method_name(m) for m in methods] + tests,
                    [[str(row["calls"])] + [f"{row[m]:.3f}" for m in methods]
                     + [f"{row[t]:.2g}" for t in tests] for row in rows])
    by_click = summary_rows(results, per="click")
    lines += ["", "The same per click, what the clinician pays (one per pair answered, k − 1 "
              "per ranking of k): the recommendation's mean score once the expert has made "
              "that many clicks (the last row: the most every run reached).", ""]
    lines += _table(["clicks"] + [method_name(m) for m in methods] + tests,
                    [[str(row["clicks"])] + [f"{row[m]:.3f}" for m in methods]
                     + [f"{row[t]:.2g}" for t in tests] for row in by_click])
    paper = [m for m in methods if m != "ppl" and not m.startswith("ppl-ei")]
    if reference != "ppl" and "ppl" in methods and paper:
        # The paper's claim is about PPL against its two baselines.
        versus = [r for r in results if r.method == "ppl" or r.method in paper]
        rows = summary_rows(versus, reference="ppl")
        tests = [k for k in rows[0] if k.startswith("p(")]
        lines += ["", "The paper's claim, PPL against its baselines: one-sided Mann–Whitney "
                  "p-values that PPL's scores are lower.", ""]
        lines += _table(["calls"] + tests,
                        [[str(row["calls"])] + [f"{row[t]:.2g}" for t in tests] for row in rows])
    done = outcomes(results)
    lines += ["", f"At the last call: runs whose recommended policy scores below {CURED} "
              "(the tumor cleared early: the cure basin), clicks (comparisons the expert "
              "made) and contradictions left (cycles), per run on average.", ""]
    lines += _table(["method", "cured", "clicks", "contradictions"],
                    [[method_name(m), f"{done[m]['cured']} / {done[m]['runs']}",
                      f"{done[m]['clicks']:.0f}", f"{done[m]['conflicts']:.2f}"]
                     for m in methods])
    if generalisation is not None:
        lines += generalisation_markdown(generalisation)
    return "\n".join(lines) + "\n"


def write_reproduction(results: Sequence[RunResult], out: Path, meta: Mapping,
                       references: Mapping[str, float] | None = None,
                       generalisation: Mapping | None = None) -> dict[str, Path]:
    """Write runs.csv, clicks.csv, best_policies.json, figure1.html and summary.md into
    ``out``, and
    generalisation.json when the policies were tested on held-out patients.

    ``references`` (label → score) are reference treatments drawn and listed beside the runs.
    """
    out.mkdir(parents=True, exist_ok=True)
    paths = {name: out / name for name in
             ("runs.csv", "clicks.csv", "best_policies.json", "figure1.html", "summary.md")}
    write_runs_csv(results, paths["runs.csv"])
    write_runs_csv(results, paths["clicks.csv"], per="click")
    write_best_policies(results, paths["best_policies.json"])
    write_figure(results, paths["figure1.html"], references)
    paths["summary.md"].write_text(summary_markdown(results, meta, references, generalisation))
    if generalisation is not None:
        paths["generalisation.json"] = out / "generalisation.json"
        paths["generalisation.json"].write_text(json.dumps(generalisation, indent=1))
    return paths
