"""plotly figures shared by the command line, the API and reports."""

from __future__ import annotations

from collections.abc import Sequence

import plotly.graph_objects as go
from plotly.subplots import make_subplots

from ..core.sim.cancer import Trajectory

TUMOR_COLOR = "#c0392b"
TOXICITY_COLOR = "#8e44ad"
DOSE_COLOR = "rgba(41, 128, 185, 0.45)"
SURVIVAL_COLOR = "#27ae60"


def trajectory_figure(trajectory: Trajectory, title: str = "Simulated treatment") -> go.Figure:
    """Tumor and toxicity lines over dose bars, survival underneath, per month."""
    return trajectories_figure([(title, trajectory)], title=title)


def trajectories_figure(items: Sequence[tuple[str, Trajectory]], title: str = "") -> go.Figure:
    """One column per trajectory, all on the same axes so they compare at a glance."""
    n = len(items)
    if n == 0:
        raise ValueError("no trajectory to draw")
    fig = make_subplots(
        rows=2, cols=n, shared_xaxes=True, shared_yaxes=True, row_heights=[0.7, 0.3],
        vertical_spacing=0.08,
        subplot_titles=[label for label, _ in items] if n > 1 else None,
        specs=[[{"secondary_y": True}] * n, [{}] * n],
    )
    top = 0.0
    for col, (_, traj) in enumerate(items, start=1):
        months = list(range(traj.horizon + 1))
        first = col == 1
        fig.add_trace(go.Bar(x=months[:-1], y=traj.dose, name="dose", marker_color=DOSE_COLOR,
                             legendgroup="dose", showlegend=first,
                             hovertemplate="month %{x}<br>dose %{y:.3f}<extra></extra>"),
                      row=1, col=col, secondary_y=True)
        fig.add_trace(go.Scatter(x=months, y=traj.tumor, name="tumor", mode="lines+markers",
                                 line_color=TUMOR_COLOR, legendgroup="tumor", showlegend=first),
                      row=1, col=col, secondary_y=False)
        fig.add_trace(go.Scatter(x=months, y=traj.toxicity, name="toxicity",
                                 mode="lines+markers", line_color=TOXICITY_COLOR,
                                 legendgroup="toxicity", showlegend=first),
                      row=1, col=col, secondary_y=False)
        fig.add_trace(go.Scatter(x=months, y=traj.survival, name="survival", mode="lines",
                                 line_color=SURVIVAL_COLOR, legendgroup="survival",
                                 showlegend=first),
                      row=2, col=col)
        top = max(top, float(traj.tumor.max()), float(traj.toxicity.max()))
        fig.update_yaxes(range=[0, 1], tickmode="linear", dtick=0.25, showgrid=False,
                         title_text="dose" if col == n else None,
                         row=1, col=col, secondary_y=True)
        for row in (1, 2):
            fig.update_xaxes(range=[-0.5, traj.horizon + 0.5], dtick=1, row=row, col=col)
        fig.update_xaxes(title_text="month", row=2, col=col)
    fig.update_yaxes(range=[0, top * 1.05 + 1e-9], title_text="size", row=1, col=1,
                     secondary_y=False)
    fig.update_yaxes(range=[0, 1.02], title_text="survival", row=2, col=1)
    fig.update_layout(title=title or None, bargap=0.3, template="plotly_white",
                      legend_orientation="h", legend_y=-0.15)
    return fig


METHOD_COLORS = {"ppl-ei": "#16a085", "ppl": "#c0392b", "ppl-parametric": "#2980b9",
                 "es": "#7f8c8d"}
VARIANT_COLORS = ("#8e44ad", "#d35400", "#2c3e50", "#27ae60")
METHOD_NAMES = {"ppl-ei": "PPL-EI", "ppl": "PPL", "ppl-parametric": "PPL-Parametric",
                "es": "(1+11)-ES"}
SETTING_SYMBOLS = {"gamma": "γ", "prior_scale": "s", "sigma0": "σ0", "alpha0": "α0"}


def method_name(spec: str) -> str:
    """A readable name of a method spec: ``ppl-parametric:gamma=5e5`` →
    ``PPL-Parametric (γ = 5e5)``."""
    name, *settings = spec.split(":")
    base = METHOD_NAMES.get(name, name)
    if not settings:
        return base
    parts = []
    for item in settings:
        key, _, value = item.partition("=")
        parts.append(f"{SETTING_SYMBOLS.get(key, key)} = {value}")
    return f"{base} ({', '.join(parts)})"


def figure1(bands: dict[str, tuple], n_runs: dict[str, int], title: str = "",
            references: dict[str, float] | None = None) -> go.Figure:
    """Mean best score and its 95% band against expert calls, one line per method.

    ``bands`` maps a method to (mean, low, high) arrays indexed by calls − 1;
    ``references`` draws labelled horizontal lines (a reference treatment's score).
    """
    fig = go.Figure()
    variants = iter(VARIANT_COLORS * 4)
    for method, (mean, low, high) in bands.items():
        color = METHOD_COLORS.get(method) or next(variants)
        calls = list(range(1, len(mean) + 1))
        name = f"{method_name(method)} ({n_runs[method]} runs)"
        fig.add_trace(go.Scatter(x=calls + calls[::-1], y=list(high) + list(low)[::-1],
                                 fill="toself", fillcolor=color, opacity=0.15,
                                 line_width=0, hoverinfo="skip", showlegend=False,
                                 legendgroup=method))
        fig.add_trace(go.Scatter(x=calls, y=list(mean), mode="lines", name=name,
                                 line_color=color, legendgroup=method,
                                 hovertemplate="%{x} calls: %{y:.3f}<extra>" + name + "</extra>"))
    for label, value in (references or {}).items():
        fig.add_hline(y=value, line_dash="dot", line_color="#555555", line_width=1,
                      annotation_text=label, annotation_position="top left",
                      annotation_font_size=11)
    fig.update_layout(
        title=title or "Best policy's score (max of tumor and toxicity) vs expert calls",
        xaxis_title="expert calls (policies demonstrated)",
        yaxis_title="score of the recommended policy (lower is better)",
        template="plotly_white", legend_x=0.6, legend_y=0.95)
    return fig
