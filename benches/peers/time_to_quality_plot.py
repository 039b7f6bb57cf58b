#!/usr/bin/env python3
"""Validation success against wall seconds, one line per learner, one panel per scenario, from the
curves.csv that benches/time_to_quality.sh writes; an SVG drawn by hand (no plotting library).

    python3 benches/peers/time_to_quality_plot.py data/runs/time-to-quality/curves.csv docs/figures/time-to-quality.svg
"""

from __future__ import annotations

import csv
import sys
from collections import defaultdict

COLORS = {
    "qtable": "#7f7f7f", "dqn": "#1f77b4", "dqn 64-64": "#17becf", "dqn 256-256 LN": "#1f77b4", "pqn": "#2ca02c",
    "sb3-dqn": "#d62728", "sb3-ppo": "#ff7f0e", "cleanrl-ppo": "#9467bd",
}
THRESHOLDS = (0.60, 0.75, 0.85, 0.90)


def main(src: str, dst: str) -> None:
    curves: dict[str, dict[str, list[tuple[float, float]]]] = defaultdict(lambda: defaultdict(list))
    for r in csv.DictReader(open(src)):
        curves[r["scenario"]][r["learner"]].append((float(r["wall_s"]), float(r["success_rate"])))
    scenarios = sorted(curves, key=lambda s: (not s.startswith("slow"), s))
    learners = list(dict.fromkeys(l for s in scenarios for l in curves[s]))
    xmax = max(x for s in scenarios for c in curves[s].values() for x, _ in c)
    step = next(t for t in (60, 120, 300, 600, 900, 1800, 3600) if xmax / t <= 8)
    xmax = step * -(-xmax // step)
    pw, ph, ml, mt, mb, gap = 420, 260, 50, 30, 40, 30
    width = ml + len(scenarios) * (pw + gap) + 130
    height = mt + ph + mb
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
           f'font-family="sans-serif" font-size="11">', f'<rect width="{width}" height="{height}" fill="white"/>']
    for k, sc in enumerate(scenarios):
        x0 = ml + k * (pw + gap)
        sx = lambda x: x0 + pw * x / xmax  # noqa: E731
        sy = lambda y: mt + ph * (1 - y)  # noqa: E731
        out.append(f'<text x="{x0 + pw / 2}" y="{mt - 10}" text-anchor="middle" font-size="13">{sc}</text>')
        for i in range(11):
            y = i / 10
            out.append(f'<line x1="{x0}" x2="{x0 + pw}" y1="{sy(y)}" y2="{sy(y)}" stroke="#eee"/>')
            if i % 2 == 0:
                out.append(f'<text x="{x0 - 5}" y="{sy(y) + 4}" text-anchor="end">{y:.1f}</text>')
        for t in THRESHOLDS:
            out.append(f'<line x1="{x0}" x2="{x0 + pw}" y1="{sy(t)}" y2="{sy(t)}" stroke="#bbb" stroke-dasharray="3,3"/>')
        for i in range(int(xmax // step) + 1):
            x = i * step
            out.append(f'<line x1="{sx(x)}" x2="{sx(x)}" y1="{mt}" y2="{mt + ph}" stroke="#eee"/>')
            out.append(f'<text x="{sx(x)}" y="{mt + ph + 14}" text-anchor="middle">{x:.0f}</text>')
        out.append(f'<rect x="{x0}" y="{mt}" width="{pw}" height="{ph}" fill="none" stroke="black"/>')
        out.append(f'<text x="{x0 + pw / 2}" y="{mt + ph + 32}" text-anchor="middle">wall seconds (validation included)</text>')
        if k == 0:
            out.append(f'<text x="14" y="{mt + ph / 2}" text-anchor="middle" '
                       f'transform="rotate(-90 14 {mt + ph / 2})">validation success</text>')
        for learner, points in curves[sc].items():
            points = sorted(points)
            path = " ".join(f"{sx(x):.1f},{sy(y):.1f}" for x, y in points)
            color = COLORS.get(learner, "black")
            out.append(f'<polyline points="{path}" fill="none" stroke="{color}" stroke-width="1.6"/>')
            out += [f'<circle cx="{sx(x):.1f}" cy="{sy(y):.1f}" r="1.8" fill="{color}"/>' for x, y in points]
    lx = ml + len(scenarios) * (pw + gap)
    for i, learner in enumerate(learners):
        y = mt + 10 + 18 * i
        color = COLORS.get(learner, "black")
        out.append(f'<line x1="{lx}" x2="{lx + 20}" y1="{y}" y2="{y}" stroke="{color}" stroke-width="2"/>')
        out.append(f'<text x="{lx + 26}" y="{y + 4}">{learner}</text>')
    out.append("</svg>")
    open(dst, "w").write("\n".join(out) + "\n")


if __name__ == "__main__":
    main(*sys.argv[1:3])
