#!/usr/bin/env python3
"""The planner's budget curves (docs/study.md, "The planner's budget curves").

  planner_budget_table.py POINTS.jsonl OUT.svg > table.md

POINTS.jsonl holds one `evasion planner-budget --json` object a line. Prints the table (one row per
scenario, family and budget) and whether each curve reached its ceiling (the last 10x of budget
added less than 0.01), and draws success against simulated steps per decision (log scale) into
OUT.svg.
"""
import json
import math
import sys

COLORS = {"candidates": "#1f77b4", "shooting": "#d62728"}


def read(path):
    return [json.loads(line) for line in open(path) if line.strip()]


def curves(points):
    out = {}
    for p in points:
        out.setdefault((p["scenario"], p["family"]), []).append(p)
    for rows in out.values():
        rows.sort(key=lambda p: p["budget"])
    return out


def ceiling(rows):
    """The first budget from which every 10x step of budget tried (this one and each larger one
    with a point 10x above it) adds less than 0.01; a single flat step followed by a rise is not a
    ceiling."""
    steps = tenfold(rows)
    for k, (p, _) in enumerate(steps):
        if all(gain < 0.01 for _, gain in steps[k:]):
            return p
    return None


def tenfold(rows):
    """(point, success gained at the first budget at least 10x its own) for each point that has one."""
    out = []
    for p in rows:
        later = [q for q in rows if q["budget"] >= 10 * p["budget"]]
        if later:
            out.append((p, later[0]["success"] - p["success"]))
    return out


def table(points):
    print("| scenario | family | budget (heavy) | simulated steps per decision | success | ms per decision | s per episode |")
    print("|---|---|---|---|---|---|---|")
    cs = curves(points)
    for (s, f), rows in sorted(cs.items()):
        for p in rows:
            print(f"| {s} | {f} | {p['budget']:,} ({p['heavy_budget']:,}) | {p['steps_per_decision']:,.0f} "
                  f"| {p['success']:.3f} | {p['ms_per_decision']:.2f} | {p['s_per_episode']:.2f} |")
    print()
    for (s, f), rows in sorted(cs.items()):
        c = ceiling(rows)
        if c is None:
            gains = ", ".join(f"{p['budget']:,}: {'+' if g >= 0 else ''}{g:.3f}" for p, g in tenfold(rows))
            print(f"- {s}, {f}: the ceiling is not reached (success added by 10x the budget, from {gains}).")
        else:
            print(f"- {s}, {f}: ceiling reached at budget {c['budget']:,} (success {c['success']:.3f}; "
                  f"10x more adds less than 0.01).")


def plot(points, path):
    """One panel per scenario: success against simulated steps per decision, one line per family."""
    cs = curves(points)
    scenarios = sorted({s for s, _ in cs})
    w, h, pad = 380, 260, 45
    xs = [p["steps_per_decision"] for p in points]
    lo, hi = math.log10(min(xs)) - 0.1, math.log10(max(xs)) + 0.1
    ys = [p["success"] for p in points]
    ylo, yhi = math.floor(min(ys) * 20) / 20, math.ceil(max(ys) * 20) / 20
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{len(scenarios) * w}" height="{h + 60}" '
             'font-family="sans-serif" font-size="11">']
    for k, s in enumerate(scenarios):
        x0 = k * w
        X = lambda v: x0 + pad + (w - pad - 10) * (math.log10(v) - lo) / (hi - lo)
        Y = lambda v: 20 + (h - 40) * (1 - (v - ylo) / max(yhi - ylo, 1e-9))
        parts.append(f'<text x="{x0 + w / 2}" y="14" text-anchor="middle" font-size="13">{s}</text>')
        parts.append(f'<rect x="{x0 + pad}" y="20" width="{w - pad - 10}" height="{h - 40}" fill="none" stroke="#888"/>')
        for t in (ylo, (ylo + yhi) / 2, yhi):
            parts.append(f'<text x="{x0 + pad - 4}" y="{Y(t) + 4}" text-anchor="end">{t:.2f}</text>')
        for e in range(math.ceil(lo), math.floor(hi) + 1):
            parts.append(f'<text x="{X(10 ** e)}" y="{h - 6}" text-anchor="middle">1e{e}</text>')
        for (sc, f), rows in sorted(cs.items()):
            if sc != s:
                continue
            pts = " ".join(f"{X(p['steps_per_decision']):.1f},{Y(p['success']):.1f}" for p in rows)
            parts.append(f'<polyline points="{pts}" fill="none" stroke="{COLORS.get(f, "#555")}"/>')
            for p in rows:
                parts.append(f'<circle cx="{X(p["steps_per_decision"]):.1f}" cy="{Y(p["success"]):.1f}" '
                             f'r="3.5" fill="{COLORS.get(f, "#555")}"/>')
    for i, f in enumerate(sorted({f for _, f in cs})):
        x = 60 + i * 200
        parts.append(f'<circle cx="{x}" cy="{h + 30}" r="4" fill="{COLORS.get(f, "#555")}"/>')
        parts.append(f'<text x="{x + 8}" y="{h + 34}">{f}</text>')
    parts.append(f'<text x="{len(scenarios) * w - 10}" y="{h + 34}" text-anchor="end">x: simulated steps per '
                 'decision (log); y: success on training episodes</text></svg>')
    open(path, "w").write("\n".join(parts) + "\n")


if __name__ == "__main__":
    pts = read(sys.argv[1])
    table(pts)
    plot(pts, sys.argv[2])
