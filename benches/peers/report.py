"""Builds the peer-comparison markdown table from the peer scripts' lines and criterion's results.

Our figures come from `<criterion>/<group>/<id>/new/estimates.json` (median ns per iteration) and
`benchmark.json` (Throughput::Elements per iteration, 1 if unset). A row names its criterion id. A row whose bench file is absent from benches/ reads "missing"; a result older than `--since`
is marked "(stale)".
"""
import argparse
import glob
import json
import os
import re

# FLOPs of one update: online forward + backward (2x forward) + target forward, per sample.
def update_flops(sizes, batch=64):
    forward = sum(2 * a * b for a, b in zip(sizes[:-1], sizes[1:]))
    return 4 * forward * batch


def si(value, unit):
    for scale, prefix in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if abs(value) >= scale:
            return f"{value / scale:.3g} {prefix}{unit}"
    return f"{value:.3g} {unit}"


class Ours:
    def __init__(self, criterion, root, since, logs):
        self.root, self.since, self.logs = root, since, logs
        self.results = {}  # full id -> result directory
        for path in glob.glob(os.path.join(glob.escape(criterion), "**", "new", "benchmark.json"),
                              recursive=True):
            with open(path) as f:
                self.results[json.load(f)["full_id"]] = os.path.dirname(path)

    def ids_of(self, bench):
        """The ids that `cargo bench --bench <bench>` reported in its log (else: ids under a
        group named like the bench)."""
        log = os.path.join(self.logs, f"cargo_{bench}.log") if self.logs else ""
        if os.path.exists(log):
            with open(log) as f:
                return [m.group(1) for m in re.finditer(r"^Benchmarking (.+): Analyzing$", f.read(), re.M)]
        return [i for i in self.results if i.split("/")[0].startswith(bench)]

    def rate(self, bench, full_id=None):
        """(per-second rate, id, stale) for `full_id`, or for the fastest of the bench's ids; a
        reason string when there is none."""
        if not os.path.exists(os.path.join(self.root, "benches", bench + ".rs")):
            return f"missing (no benches/{bench}.rs)"
        ids = [full_id] if full_id else self.ids_of(bench)
        ids = [i for i in ids if i in self.results]
        if not ids:
            return f"missing (no criterion result {full_id or 'from bench ' + bench})"
        best = None
        for ident in ids:
            d = self.results[ident]
            with open(os.path.join(d, "estimates.json")) as f:
                median_ns = json.load(f)["median"]["point_estimate"]
            with open(os.path.join(d, "benchmark.json")) as f:
                throughput = json.load(f).get("throughput") or {}
            rate = throughput.get("Elements", 1) / (median_ns * 1e-9)
            if best is None or rate > best[0]:
                best = (rate, ident, os.path.getmtime(os.path.join(d, "estimates.json")) < self.since)
        return best


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--peers", required=True)
    ap.add_argument("--criterion", required=True)
    ap.add_argument("--root", required=True)
    ap.add_argument("--since", type=float, default=0.0)
    ap.add_argument("--logs", default="", help="folder with run.sh's cargo_<bench>.log files")
    args = ap.parse_args()

    peers = {}
    with open(args.peers) as f:
        for line in f:
            parts = line.split()
            if len(parts) == 3:
                peers[parts[0]] = float(parts[1])
    ours = Ours(args.criterion, args.root, args.since, args.logs)

    rows = []

    def row(label, peer_key, bench, full_id, unit, target, check, latency=False, transform=None):
        peer = peers.get(peer_key)
        mine = ours.rate(bench, full_id)
        if peer is not None and transform:
            peer = transform(peer)
        peer_cell = "failed" if peer is None else (f"{peer:.3g} us" if latency else si(peer, unit))
        if isinstance(mine, str):
            rows.append((label, peer_cell, mine, "", f"{target}"))
            return
        rate, ident, stale = mine
        value = 1e6 / rate if latency else rate
        if transform:
            value = transform(value)
        ours_cell = (f"{value:.3g} us" if latency else si(value, unit)) + f" `{ident}`"
        ours_cell += " (stale)" if stale else ""
        ratio = "" if peer is None else (peer / value if latency else value / peer)
        ratio_cell = "" if ratio == "" else (f"{ratio:,.0f}x" if ratio >= 100 else f"{ratio:.3g}x")
        if check is not None:
            met = check(value, None if ratio == "" else ratio)
            target = f"{target}: {'yes' if met else 'no'}"
        rows.append((label, peer_cell, ours_cell, ratio_cell, target))

    row("env steps/s, n=3, voronoi vs MPE2 simple_tag 3 adv", "mpe_simple_tag_3adv", "sim_step",
        "sim_step/voronoi/3", "steps/s", ">= 3 M/s and >= 1000x",
        lambda v, r: v >= 3e6 and r is not None and r >= 1000)
    row("env steps/s, n=3, pure vs MPE2 simple_tag 3 adv", "mpe_simple_tag_3adv", "sim_step",
        "sim_step/pure/3", "steps/s", ">= 10 M/s", lambda v, r: v >= 10e6)
    row("env steps/s, n=3, pure vs numpy batched point-mass (1024 envs)",
        "numpy_pointmass_1024envs_3pure", "sim_step", "sim_step/pure/3", "steps/s", "(none)", None)
    row("env steps/s, n=6, voronoi vs MPE2 simple_tag 6 adv", "mpe_simple_tag_6adv", "sim_step",
        "sim_step/voronoi/6", "steps/s", ">= 1000x", lambda v, r: r is not None and r >= 1000)
    for peer_key, name in (("jax_dqn_update_20-64-64-5", "JAX jit"),
                           ("jax_dqn_update_20-64-64-5_fused16", "JAX lax.scan x16"),
                           ("torch_dqn_update_20-64-64-5", "PyTorch")):
        row(f"DQN update 20-64-64-5, batch 64 vs {name}", peer_key, "dqn_update",
            "update_batch64/20-64-64-5", "updates/s", ">= 20,000/s", lambda v, r: v >= 2e4)
    big = [20, 256, 256, 5]
    for peer_key, name in (("jax_dqn_update_20-256-256-5", "JAX jit"),
                           ("jax_dqn_update_20-256-256-5_fused16", "JAX lax.scan x16"),
                           ("torch_dqn_update_20-256-256-5", "PyTorch")):
        row(f"DQN update 20-256-256-5, batch 64 vs {name}", peer_key, "dqn_update",
            "update_batch64/20-256-256-5", "updates/s", "above JAX",
            lambda v, r: r is not None and r > 1)
    row("  same, as GFLOP/s (vs JAX jit)", "jax_dqn_update_20-256-256-5", "dqn_update",
        "update_batch64/20-256-256-5", "FLOP/s", f"(none; {update_flops(big) / 1e6:.1f} MFLOP per update)",
        None, transform=lambda u: u * update_flops(big))
    for peer_key, name in (("jax_greedy_action_20-64-64-5", "JAX jit"),
                           ("torch_greedy_action_20-64-64-5", "PyTorch no_grad")):
        row(f"greedy action latency 20-64-64-5 vs {name}", peer_key, "dqn_update",
            "greedy_action/20-64-64-5/hand_loop", "", "< 1 us", lambda v, r: v < 1.0,
            latency=True)
    best_np = max(("numpy_tabular_add_at", "numpy_tabular_fancy"), key=lambda k: peers.get(k, 0))
    row(f"tabular Q update vs numpy vectorized ({best_np.split('_')[-1]})", best_np, "qtable",
        "qtable/eq13_update", "updates/s", ">= 50 M/s", lambda v, r: v >= 50e6)
    row("tabular Q update vs numpy Python loop", "numpy_tabular_loop", "qtable",
        "qtable/eq13_update", "updates/s", ">= 50 M/s", lambda v, r: v >= 50e6)
    row("DQN training loop env steps/s vs SB3 DQN CartPole", "sb3_dqn_cartpole", "train_loop",
        "train_loop/dqn-paper", "steps/s", ">= 50,000 steps/s", lambda v, r: v >= 5e4)

    print("| row | peer | ours | ratio | target: met? |")
    print("|---|---|---|---|---|")
    for r in rows:
        print("| " + " | ".join(r) + " |")
    print("\nratio = ours / peer for rates, peer / ours for latency (above 1: we are faster).")


if __name__ == "__main__":
    main()
