"""PQN against the DQN (data/study/pqn.sh): the budget of the same wall time, and the table and
plot of held-out success against training wall time.

  pqn_table.py budget DQN.csv PQN.csv
      PQN's env steps in the DQN's mean training wall time (PQN's rate in PQN.csv), rounded to
      a million.
  pqn_table.py table DQN.csv PQN_10X.csv PQN_SAME.csv OUT.svg
      a markdown table on stdout (per scenario: mean held-out success over seeds, its range,
      mean training seconds) and the plot into OUT.svg.
"""
import csv
import statistics
import sys


def read(path):
    return [r for r in csv.DictReader(open(path)) if r["seed"] != ""]


def budget(dqn, pqn):
    wall = statistics.mean(float(r["train_wall_s"]) for r in dqn)
    rate = sum(int(r["steps"]) for r in pqn) / sum(float(r["train_wall_s"]) for r in pqn)
    return max(1, round(wall * rate / 1e6)) * 1_000_000


SCENARIOS = ["slow-3", "slow-4", "fast-3", "fast-4"]
COLORS = {"DQN": "#c0504d", "PQN, 10x env steps": "#4f81bd", "PQN, same wall time": "#9bbb59"}


def table(groups, svg):
    print("| scenario | learner | env steps | held-out success, mean [min, max] over seeds | training s per run |")
    print("|---|---|---|---|---|")
    for s in SCENARIOS:
        for name, rows in groups.items():
            rs = [r for r in rows if r["scenario"] == s]
            if not rs:
                continue
            rates = [float(r["success_rate"]) for r in rs]
            wall = statistics.mean(float(r["train_wall_s"]) for r in rs)
            print(f"| {s} | {name} | {int(rs[0]['steps']):,} | {statistics.mean(rates):.3f} "
                  f"[{min(rates):.3f}, {max(rates):.3f}] | {wall:.1f} |")
    plot(groups, svg)


def plot(groups, path):
    """Four panels, held-out success (0..1) against training seconds, one point per run."""
    w, h, pad = 300, 220, 40
    walls = [float(r["train_wall_s"]) for rows in groups.values() for r in rows]
    top = max(walls) * 1.05
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{4 * w}" height="{h + 60}" '
             'font-family="sans-serif" font-size="11">']
    for k, s in enumerate(SCENARIOS):
        x0 = k * w
        parts.append(f'<text x="{x0 + w / 2}" y="14" text-anchor="middle" font-size="13">{s}</text>')
        parts.append(f'<rect x="{x0 + pad}" y="20" width="{w - pad - 10}" height="{h - 40}" '
                     'fill="none" stroke="#888"/>')
        for t in (0.0, 0.5, 1.0):
            y = 20 + (h - 40) * (1 - t)
            parts.append(f'<text x="{x0 + pad - 4}" y="{y + 4}" text-anchor="end">{t:.1f}</text>')
        parts.append(f'<text x="{x0 + pad}" y="{h - 6}">0 s</text>')
        parts.append(f'<text x="{x0 + w - 10}" y="{h - 6}" text-anchor="end">{top:.0f} s</text>')
        for name, rows in groups.items():
            for r in rows:
                if r["scenario"] != s:
                    continue
                x = x0 + pad + (w - pad - 10) * float(r["train_wall_s"]) / top
                y = 20 + (h - 40) * (1 - float(r["success_rate"]))
                parts.append(f'<circle cx="{x:.1f}" cy="{y:.1f}" r="3.5" fill="{COLORS[name]}"/>')
    for i, name in enumerate(groups):
        x = 60 + i * 260
        parts.append(f'<circle cx="{x}" cy="{h + 30}" r="4" fill="{COLORS[name]}"/>')
        parts.append(f'<text x="{x + 8}" y="{h + 34}">{name}</text>')
    parts.append(f'<text x="{4 * w - 10}" y="{h + 34}" text-anchor="end">x: training seconds; '
                 'y: held-out success</text></svg>')
    open(path, "w").write("\n".join(parts) + "\n")


if __name__ == "__main__":
    if sys.argv[1] == "budget":
        print(budget(read(sys.argv[2]), read(sys.argv[3])))
    else:
        table({"DQN": read(sys.argv[2]), "PQN, 10x env steps": read(sys.argv[3]),
               "PQN, same wall time": read(sys.argv[4])}, sys.argv[5])
