"""plotly figures shared by the command line, the API and reports."""

from __future__ import annotations

from collections.abc import Sequence

import plotly.graph_objects as go
from plotly.subplots import make_subplots

from .core.cancer import Trajectory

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
        rows=2, cols=n, shared_xaxes=True, shared_yaxes=True, row_heights=[0.7, 0.3], vertical_spacing=0.08,
        subplot_titles=[label for label, _ in items] if n > 1 else None,
        specs=[[{"secondary_y": True}] * n, [{}] * n],
    )
    top = 0.0
    for col, (label, traj) in enumerate(items, start=1):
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


METHOD_COLORS = {"ppl": "#c0392b", "ppl-parametric": "#2980b9", "es": "#7f8c8d"}
METHOD_NAMES = {"ppl": "PPL", "ppl-parametric": "PPL-Parametric", "es": "(1+11)-ES"}


def figure1(bands: dict[str, tuple], n_runs: dict[str, int], title: str = "") -> go.Figure:
    """Mean best score and its 95% band against expert calls, one line per method.

    ``bands`` maps a method to (mean, low, high) arrays indexed by calls − 1.
    """
    fig = go.Figure()
    for method, (mean, low, high) in bands.items():
        color = METHOD_COLORS.get(method, "#333333")
        calls = list(range(1, len(mean) + 1))
        name = f"{METHOD_NAMES.get(method, method)} ({n_runs[method]} runs)"
        fig.add_trace(go.Scatter(x=calls + calls[::-1], y=list(high) + list(low)[::-1],
                                 fill="toself", fillcolor=color, opacity=0.15,
                                 line_width=0, hoverinfo="skip", showlegend=False,
                                 legendgroup=method))
        fig.add_trace(go.Scatter(x=calls, y=list(mean), mode="lines", name=name,
                                 line_color=color, legendgroup=method,
                                 hovertemplate="%{x} calls: %{y:.3f}<extra>" + name + "</extra>"))
    fig.update_layout(
        title=title or "Best policy's score (max of tumor and toxicity) vs expert calls",
        xaxis_title="expert calls (policies demonstrated)",
        yaxis_title="score of the recommended policy (lower is better)",
        template="plotly_white", legend_x=0.6, legend_y=0.95)
    return fig
