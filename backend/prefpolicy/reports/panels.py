"""Files written by ``prefpolicy reproduce --panel``: the curves per click, the document of
the panel's figures, and a summary, of the runs of core/study/panels.py."""

from __future__ import annotations

import csv
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..core.study.panels import PanelRun, panel_summary

PANEL = "panel"
ALIKE = "panel, answers alike"


def alone(name: str) -> str:
    """The label of a member answering alone."""
    return f"{name} alone"


def panel_document(results: Sequence[PanelRun], names: Sequence[str]) -> dict[str, Any]:
    """The panel's figures (``clicks``, ``reliability``, ``ranked_correctly``, as the
    ``--json`` output gives them), with the same panel weighing every answer alike
    (``answers_alike``) and each member alone (``alone``)."""
    doc = panel_summary(results, PANEL)
    labels = {r.label for r in results}
    if ALIKE in labels:
        doc["answers_alike"] = {"clicks": panel_summary(results, ALIKE)["clicks"]}
    doc["alone"] = {}
    for name in names:
        if alone(name) in labels:
            own = panel_summary(results, alone(name))
            doc["alone"][name] = {"clicks": own["clicks"], **own["reliability"][name]}
    return doc


def write_panel_files(results: Sequence[PanelRun], out: Path, names: Sequence[str],
                      meta: Mapping[str, Any]) -> dict[str, Path]:
    """``panel_clicks.csv`` (a row per variant, run and click: the recommendation's true
    score) and ``panel.json`` (the settings and :func:`panel_document`) in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    paths = {"clicks": out / "panel_clicks.csv", "document": out / "panel.json"}
    with paths["clicks"].open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["variant", "run", "clicks", "best_score"])
        for res in results:
            for k, score in enumerate(res.click_scores):
                writer.writerow([res.label, res.run, k, repr(float(score))])
    doc = {"settings": dict(meta), **panel_document(results, names)}
    paths["document"].write_text(json.dumps(doc, indent=1))
    return paths


def panel_markdown(results: Sequence[PanelRun], names: Sequence[str],
                   meta: Mapping[str, Any]) -> str:
    """The summary printed: the mean true score per click of every variant, and each
    member's true and estimated rate of mistakes."""
    doc = panel_document(results, names)
    variants = list(dict.fromkeys(r.label for r in results))
    clicks = list(doc["clicks"])
    lines = ["# An emulated panel", "", *(f"- {k}: {v}" for k, v in meta.items()), "",
             "Mean true score of the recommended policy after c clicks (lower is better):", "",
             "| variant | " + " | ".join(clicks) + " |", "|---|" + "---|" * len(clicks)]
    for label in variants:
        own = panel_summary(results, label)["clicks"]
        lines.append(f"| {label} | " + " | ".join(f"{own[c]:.3f}" for c in clicks) + " |")
    lines += ["", "Each member's rate of mistakes, true and estimated by the panel's learner "
              "(mean ± sd over runs):", "", "| member | true | estimated |", "|---|---|---|"]
    for name, r in doc["reliability"].items():
        lines.append(f"| {name} | {r['true']:g} | {r['estimated_mean']:.3f} ± "
                     f"{r['estimated_sd']:.3f} |")
    ranked = doc["ranked_correctly"]
    if ranked is not None:
        best = min(doc["reliability"], key=lambda n: doc["reliability"][n]["true"])
        lines += ["", f"The most reliable member ({best}) is estimated the most reliable in "
                  f"{100 * ranked:.0f}% of runs."]
    return "\n".join(lines) + "\n"
