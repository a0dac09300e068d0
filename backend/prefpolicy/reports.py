"""Files written by ``prefpolicy reproduce``: the runs, the best policies, Figure 1, a summary."""

from __future__ import annotations

import csv
import json
from collections.abc import Mapping, Sequence
from pathlib import Path

from .charts import METHOD_NAMES, figure1
from .core.experiment import RunResult, curves, mean_band, summary_rows


def write_runs_csv(results: Sequence[RunResult], path: Path) -> None:
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["method", "run", "calls", "best_score"])
        for res in results:
            for k, score in enumerate(res.best_scores):
                writer.writerow([res.method, res.run, k + 1, repr(float(score))])


def write_best_policies(results: Sequence[RunResult], path: Path) -> None:
    data: dict[str, list] = {}
    for res in results:
        data.setdefault(res.method, []).append({
            "run": res.run, "params": res.best_params.tolist(),
            "score": float(res.best_scores[-1]), "comparisons": res.n_comparisons,
        })
    path.write_text(json.dumps(data, indent=1))


def write_figure(results: Sequence[RunResult], path: Path) -> None:
    by_method = curves(results)
    bands = {m: mean_band(v) for m, v in by_method.items()}
    fig = figure1(bands, {m: v.shape[0] for m, v in by_method.items()})
    fig.write_html(path, include_plotlyjs=True)


def summary_markdown(results: Sequence[RunResult], meta: Mapping) -> str:
    rows = summary_rows(results)
    methods = list(curves(results))
    tests = [k for k in rows[0] if k.startswith("p(")] if rows else []
    head = ["calls"] + [METHOD_NAMES.get(m, m) for m in methods] + tests
    lines = ["# Figure 1: best score vs expert calls", ""]
    lines += [f"- {key}: {value}" for key, value in meta.items()]
    lines += ["", "Mean score of the recommended policy (lower is better); p-values of "
              "one-sided Mann–Whitney tests that PPL's scores are lower.", ""]
    lines.append("| " + " | ".join(head) + " |")
    lines.append("|" + "---|" * len(head))
    for row in rows:
        cells = [str(row["calls"])] + [f"{row[m]:.3f}" for m in methods]
        cells += [f"{row[t]:.2g}" for t in tests]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_reproduction(results: Sequence[RunResult], out: Path, meta: Mapping) -> dict[str, Path]:
    """Write runs.csv, best_policies.json, figure1.html and summary.md into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    paths = {name: out / name for name in
             ("runs.csv", "best_policies.json", "figure1.html", "summary.md")}
    write_runs_csv(results, paths["runs.csv"])
    write_best_policies(results, paths["best_policies.json"])
    write_figure(results, paths["figure1.html"])
    paths["summary.md"].write_text(summary_markdown(results, meta))
    return paths
