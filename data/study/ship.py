#!/usr/bin/env python3
"""Ships every policy once: trains each learner of LEARNERS below on this code, measures it on the
1000 held-out episodes every shipped policy is measured on (seed base 2000000, which no setting was
chosen on), writes the policies with their sidecars and every results table the README and docs/
quote, each table from the JSON record of its learner's runs.

    data/study/ship.py                    # from nothing: about 4 h on 2 cores, most of it the
                                          # planner's labels (data/study/distill.sh)
    data/study/ship.py --fresh learners   # the learners from nothing (about 2 h), the distilled
                                          # students and their reports kept from an earlier run
    data/study/ship.py --fresh 0          # reuse every run folder in data/runs/ship/ whose key
                                          # matches, and the distillation's labels
    data/study/ship.py --tables-only      # train and evaluate nothing: every table and
                                          # standing.md rewritten from the runs.json records
    data/study/ship.py --learners pqn     # only these rows (the others' tables are left alone)

`data/study/ship.sh` is this script with `FRESH=1|learners|0` from the environment. EVASION_BIN
names the binary to use instead of building target/release/evasion (it must be built from this
tree: the key below knows the tree, not the binary). `--steps N`, `--episodes N`
and `--root DIR` (run folders, policies and results under DIR instead of the repository) make a
smoke run that ships nothing.

A run folder is reused only when its `ship-key` (written after the run finished) equals the key of
the run about to start: a digest of its command line, the bytes of its `--config` file, the
definition of its scenario (data/scenarios/<name>.toml, which the binary embeds) and the content of
the code (`data/study/code_version.sh --digest`), and the bytes of the policy a run starts from
(`--init`) or is guided by (`--guide`), so an edited config, scenario, source or policy file
retrains exactly the runs that depend on it.

Each learner's runs are recorded in data/study/results/<learner>-ship/runs.json: the command, the
key, the training seconds (its log.txt) and the evaluation JSON of every run and baseline evader,
and the invocation's times and code version; its table.md and the sidecars of its shipped policies
are rendered from that record. Before the learners: data/study/distill.sh (the planner distilled,
policies/<scenario>-distilled.bin, which a guided run reads); after them data/study/transfer.sh
(docs/robots.md), standing.py (the learners against the bar) and sync_tables.py. Each learner is deterministic given its seed, so a
rerun on the same code writes the same policy bytes. The wall time of each step goes to
data/study/results/ship/wall.md.
"""
import argparse
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

STUDY = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(STUDY))
sys.path.insert(0, STUDY)
import standing  # noqa: E402

SCENARIOS = ["slow-3", "slow-4", "fast-3", "fast-4"]
SEED = 1  # fixed in advance: no seed is picked on held-out results
EPISODES = 1000
SEED_BASE = 2000000
JOBS = 2  # training runs at a time
SELECT_1000 = "data/study/select-1000.toml"
# The slow DQN's budget and selection, per scenario.
DQN_SLOW = {"slow-3": (20_000_000, "data/study/dqn-slow-3-quantile-20m.toml"),
            "slow-4": (40_000_000, "data/study/dqn-slow-4-quantile-40m.toml")}
SELECTED_BY = ("seed fixed in advance; within the run, the best of the snapshots validated on validation "
               "episodes (its validation.csv)")


@dataclass
class Run:
    """One `evasion train` of a learner on one scenario."""
    scenario: str
    preset: str
    steps: int
    config: str | None  # a --config TOML under the repository, or none
    shipped: bool  # copied to policies/<scenario>-<learner>.bin with a sidecar
    init: str | None = None  # the name of the learner's run whose policy this one starts from (--init)
    guide: str | None = None  # a DQN policy file under the repository the run is held towards (--guide)

    @property
    def name(self):
        return f"{self.scenario}-{self.preset}"


@dataclass
class Learner:
    """One row of the ship: what it trains and which baselines its table measures beside it."""
    name: str  # the policies' suffix and the results folder's prefix
    agent: str  # `evasion train --agent`
    runs: list = field(default_factory=list)
    baselines: list = field(default_factory=list)  # evaders evaluated beside the runs
    selected_by: str = SELECTED_BY

    @property
    def results(self):
        return f"data/study/results/{self.name}-ship"


def qtable_runs():
    # The grid in both regimes: at 300M env steps on training seeds 1-3 it led the k-means codebook
    # on slow-3 (0.65 against 0.10 best validation) and fast-3 (0.20 against 0.14), and was still
    # rising on every seed (slow-3 0.55 at 100M, 0.65 at 300M); so a billion, about 6 min of one
    # core each (data/study/qtable-budget.sh, docs/study.md "Shipped Q-table policies").
    return [Run(s, "tuned", 1_000_000_000, "data/study/qtable/grid.toml", True) for s in SCENARIOS]


def dqn_runs():
    # The slow regime: quantile targets (QR-DQN), the step size falling to 1e-5 over the budget
    # and the snapshot chosen on 1000 validation episodes every 1M; 20M env steps on slow-3, 40M on
    # slow-4 (data/study/dqn-slow-{3-quantile-20m,4-quantile-40m}.toml; the training-seed figures
    # that chose them are in docs/study.md, "Levers on the wide DQN"). The fast preset plateaus by
    # 3M (the retune's fast cells); the paper preset, measured beside it, keeps 3M.
    runs = []
    for s in SCENARIOS:
        steps, config = DQN_SLOW.get(s, (3_000_000, None))
        runs.append(Run(s, "tuned", steps, config, True))
        runs.append(Run(s, "paper", 3_000_000, None, False))
    return runs


def pqn_runs():
    # The slow scenarios 30M env steps (the tuned preset's step size decays to 0 over 30M) on the
    # preset's 256-256 network with the 1000-episode selection, the protocol of the retune cells
    # that chose the width (docs/study.md, "The learners retuned"); the fast ones 100M with the
    # decay stretched to match and the same selection, chosen on training seeds (docs/study.md, "PQN").
    # slow-4 is a curriculum: it starts from the slow-3 run's policy, grown to the fourth pursuer
    # (best validation 0.914 against 0.866 from nothing, training seeds 1-3, docs/study.md "A
    # curriculum from 3 to 4 pursuers").
    return [Run("slow-3", "tuned", 30_000_000, SELECT_1000, True),
            Run("slow-4", "tuned", 30_000_000, SELECT_1000, True, init="slow-3-tuned"),
            Run("fast-3", "tuned", 100_000_000, "data/study/pqn-fast-100m.toml", True),
            Run("fast-4", "tuned", 100_000_000, "data/study/pqn-fast-100m.toml", True)]


QTABLE_SELECTED_BY = ("discretizer and budget chosen on training seeds 1-3 (data/study/qtable-budget.sh); "
                      + SELECTED_BY)
LEARNERS = [
    Learner("qtable", "qtable", qtable_runs(), selected_by=QTABLE_SELECTED_BY),
    # The DQN's table holds the hand-written `flee` and the default planner, the ceiling.
    Learner("dqn", "dqn", dqn_runs(), baselines=["flee", "planner"]),
    Learner("pqn", "pqn", pqn_runs()),
]
BY_NAME = {learner.name: learner for learner in LEARNERS}


def run_named(learner, name):
    """The run of `learner` called `name`."""
    return next(run for run in learner.runs if run.name == name)


# ---------------------------------------------------------------------------------------------
# The reuse key


def sha256_file(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def scenario_file(scenario):
    """The file defining `scenario`: a built-in name's TOML (embedded in the binary) or the path."""
    builtin = os.path.join(REPO, "data", "scenarios", f"{scenario}.toml")
    return builtin if os.path.exists(builtin) else os.path.join(REPO, scenario)


def code_version(*args):
    """data/study/code_version.sh, the one place that says which code a run is."""
    script = os.path.join(STUDY, "code_version.sh")
    return subprocess.run([script, *args], check=True, capture_output=True, text=True).stdout.strip()


def run_key(command, run, code_digest, init_policy=None):
    """What a run depends on, each part named; its "digest" is what a reuse compares. A run that
    starts from another's policy, or is guided by a policy file, depends on that policy's bytes too."""
    parts = {
        "command": command,
        "config_sha256": sha256_file(os.path.join(REPO, run.config)) if run.config else None,
        "scenario_sha256": sha256_file(scenario_file(run.scenario)),
        "code": code_digest,
    }
    if init_policy:
        parts["init_sha256"] = sha256_file(init_policy)
    if run.guide:
        parts["guide_sha256"] = sha256_file(os.path.join(REPO, run.guide))
    parts["digest"] = hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()
    return parts


def work_folder(learner):
    """The learner's run folders, relative to the ship's root."""
    return os.path.join("data", "runs", "ship", learner.name)


def train_command(learner, run, steps):
    """`evasion train` of `run` without its binary and --out: the part the key covers. A
    curriculum's --init names the policy of the run it starts from relative to the ship's root."""
    command = ["train", "--scenario", run.scenario, "--agent", learner.agent, "--preset", run.preset,
               "--seed", str(SEED), "--steps", str(steps)]
    if run.init:
        command += ["--init", os.path.join(work_folder(learner), run.init, "policy.bin")]
    if run.guide:
        command += ["--guide", run.guide]
    return command + (["--config", run.config] if run.config else [])


def reusable(folder, key):
    """Whether `folder` holds a finished run whose key is `key`."""
    try:
        with open(os.path.join(folder, "ship-key")) as f:
            stored = json.load(f)
    except (OSError, ValueError):
        return False
    return os.path.exists(os.path.join(folder, "policy.bin")) and stored.get("digest") == key["digest"]


def train_or_reuse(binary, root, folder, command, key):
    """Trains into `folder` unless it holds a finished run with this key; True when it trained."""
    if reusable(folder, key):
        return False
    shutil.rmtree(folder, ignore_errors=True)
    # The command's config and guide are relative to the repository (the working directory), its
    # --init to the ship's root.
    argv = [os.path.join(root, a) if i and command[i - 1] == "--init" else a for i, a in enumerate(command)]
    subprocess.run([binary, *argv, "--out", folder, "--quiet"], check=True, cwd=REPO,
                   stdout=subprocess.DEVNULL)
    # Written last: a run stopped before it finished has no key and is trained again.
    with open(os.path.join(folder, "ship-key"), "w") as f:
        json.dump(key, f, indent=2)
        f.write("\n")
    return True


def training_seconds(folder):
    """The training wall time the run's log.txt reports on its `finished:` line."""
    with open(os.path.join(folder, "log.txt")) as f:
        found = re.findall(r"finished: .* episodes, ([0-9.]+) s of training", f.read())
    return float(found[-1])


def evaluate(binary, policy, scenario, episodes):
    out = subprocess.run([binary, "eval", "--policy", policy, "--scenario", scenario, "--episodes",
                          str(episodes), "--seed-base", str(SEED_BASE), "--json"],
                         check=True, capture_output=True, text=True, cwd=REPO)
    return json.loads(out.stdout)


# ---------------------------------------------------------------------------------------------
# One learner's row of the ship


def ship_learner(learner, binary, root, version, code_digest, steps=None, episodes=EPISODES):
    """Trains (or reuses) every run of `learner`, evaluates them and its baselines, and returns the
    record its table and sidecars are rendered from."""
    work = os.path.join(root, work_folder(learner))
    os.makedirs(work, exist_ok=True)
    start = time.time()
    names = {run.name for run in learner.runs}
    for run in learner.runs:
        if run.init and (run.init not in names or run_named(learner, run.init).init):
            sys.exit(f"ship.py: {learner.name} run {run.name} starts from {run.init}, which is not one of its "
                     "runs trained from nothing")
    jobs, trained = [], []
    # Two waves: the runs from nothing, then the curricula, whose keys need their start's policy.
    for wave in (False, True):
        batch = []
        for run in (r for r in learner.runs if bool(r.init) == wave):
            command = train_command(learner, run, steps or run.steps)
            init = os.path.join(work, run.init, "policy.bin") if run.init else None
            batch.append((run, command, run_key(command, run, code_digest, init), os.path.join(work, run.name)))
        with ThreadPoolExecutor(JOBS) as pool:
            trained += list(pool.map(lambda j: train_or_reuse(binary, root, j[3], j[1], j[2]), batch))
        jobs += batch
    order = {run.name: i for i, run in enumerate(learner.runs)}
    jobs, trained = zip(*sorted(zip(jobs, trained), key=lambda jt: order[jt[0][0].name])) if jobs else ((), ())
    train_s = int(time.time() - start)
    runs = []
    for (run, command, key, folder), fresh in zip(jobs, trained):
        runs.append({
            "name": run.name, "scenario": run.scenario, "preset": run.preset, "seed": SEED,
            "steps": steps or run.steps, "config": run.config, "shipped": run.shipped,
            "command": "evasion " + " ".join(command), "key": key["digest"], "trained_now": fresh,
            "training_s": training_seconds(folder),
            "evaluation": evaluate(binary, os.path.join(folder, "policy.bin"), run.scenario, episodes),
        })
    baselines = [{"evader": evader, "scenario": s, "evaluation": evaluate(binary, evader, s, episodes)}
                 for s in SCENARIOS for evader in learner.baselines]
    return {
        "learner": learner.name,
        "agent": learner.agent,
        "work": os.path.relpath(work, root),
        "episodes": episodes,
        "seed_base": SEED_BASE,
        "jobs": JOBS,
        "cores": len(os.sched_getaffinity(0)),
        "code_version": version,
        "train_s": train_s,
        "total_s": int(time.time() - start),
        "runs": runs,
        "baselines": baselines,
    }


def sidecar(learner, record, run):
    """The JSON beside a shipped policy, in the layout `evasion` users read."""
    s = run["scenario"]
    agent = learner.agent
    if learner.name == "qtable":
        # The Q-table's sidecar names its discretizer, its config file's name (qtable/grid.toml).
        agent = f"qtable-{os.path.basename(run['config'])[:-len('.toml')]}"
    return (
        "{\n"
        f'  "policy": "policies/{s}-{learner.name}.bin",\n'
        f'  "trained_by": "{run["command"]}",\n'
        f'  "scenario_trained_on": "{s}",\n'
        f'  "agent": "{agent}",\n'
        f'  "preset": "{run["preset"]}",\n'
        f'  "seed": {run["seed"]},\n'
        f'  "env_steps": {run["steps"]},\n'
        f'  "code_version": "{record["code_version"]}",\n'
        f'  "selected_by": "{learner.selected_by}",\n'
        f'  "evaluation": {json.dumps(run["evaluation"], separators=(",", ":"))}\n'
        "}\n"
    )


# ---------------------------------------------------------------------------------------------
# Tables, from the records alone


def rate(e):
    return "%.3f [%.3f, %.3f]" % (e["success_rate"], e["wilson_low"], e["wilson_high"])


def cell(record, scenario, preset="tuned"):
    return next(r for r in record["runs"] if r["scenario"] == scenario and r["preset"] == preset)


def baseline(record, scenario, evader):
    return next(b for b in record["baselines"] if b["scenario"] == scenario and b["evader"] == evader)


def trained(rec):
    """The footers' account of the invocation: what it trained, in how long, on which code."""
    jobs = "two" if rec["jobs"] == 2 else str(rec["jobs"])
    return (f"in {rec['train_s']} s, {jobs} at a time on {rec['cores']} cores; total {rec['total_s']} s. "
            f"Code {rec['code_version']}.")


def held_out(rec):
    return (f"Success rate [95% Wilson interval] over {rec['episodes']} held-out episodes "
            f"(seed base {rec['seed_base']}); one")


def qtable_table(records):
    rec = records["qtable"]
    lines = ["| scenario | discretizer | env steps | held-out success [95% Wilson] | mean survival (s) | training s |",
             "|---|---|---|---|---|---|"]
    for s in SCENARIOS:
        r = cell(rec, s)
        kind = os.path.basename(r["config"])[:-len(".toml")]
        lines.append(f"| {s} | {kind} | {r['steps']} | {rate(r['evaluation'])} | "
                     f"{r['evaluation']['mean_survival_s']:.0f} | {r['training_s']:.1f} |")
    # The footer's line breaks are the ones the table was first written with.
    first, rest = trained(rec).split(" on ", 1)
    return lines + [
        "", held_out(rec),
        f"training run per scenario (seed {SEED}, {cell(rec, SCENARIOS[0])['steps']} env steps, 128 games of the "
        "batched simulator).",
        f"This invocation trained the runs missing from {rec['work']} {first} on", rest]


def dqn_table(records):
    rec = records["dqn"]
    lines = ["| scenario | flee | DQN, paper preset | DQN, tuned preset | planner | tuned / planner |",
             "|---|---|---|---|---|---|"]
    for s in SCENARIOS:
        tuned, paper = cell(rec, s)["evaluation"], cell(rec, s, "paper")["evaluation"]
        flee, planner = baseline(rec, s, "flee")["evaluation"], baseline(rec, s, "planner")["evaluation"]
        ratio = "%.2f" % (tuned["success_rate"] / planner["success_rate"]) if planner["success_rate"] else "-"
        lines.append(f"| {s} | {rate(flee)} | {rate(paper)} | {rate(tuned)} | {rate(planner)} | {ratio} |")
    slow, slow4 = cell(rec, "slow-3"), cell(rec, "slow-4")
    fast, paper = cell(rec, "fast-3"), cell(rec, "slow-3", "paper")
    if (slow["steps"], slow["config"]) == (slow4["steps"], slow4["config"]):
        slow_budget = f"{slow['steps']} env steps in the slow regime with {slow['config']} and"
    else:
        slow_budget = (f"{slow['steps']} env steps on slow-3 with {slow['config']}, {slow4['steps']} on "
                       f"slow-4 with {slow4['config']},")
    return lines + [
        "", held_out(rec),
        f"training run per cell (seed {SEED}; tuned preset {slow_budget}",
        f"{fast['steps']} in the fast one, paper preset {paper['steps']}). This invocation trained the runs missing",
        f"from {rec['work']} {trained(rec)}"]


def pqn_table(records):
    """PQN beside the DQN's shipped policies, both read from their records."""
    rec, dqn = records["pqn"], records["dqn"]
    lines = ["| scenario | DQN, tuned preset (shipped) | PQN, tuned preset | PQN - DQN | PQN training s |",
             "|---|---|---|---|---|"]
    for s in SCENARIOS:
        r, d = cell(rec, s), cell(dqn, s)["evaluation"]
        diff = r["evaluation"]["success_rate"] - d["success_rate"]
        lines.append(f"| {s} | {rate(d)} | {rate(r['evaluation'])} | {diff:+.3f} | {r['training_s']:.1f} |")
    slow, fast = cell(rec, "slow-3"), cell(rec, "fast-3")
    return lines + [
        "", held_out(rec),
        f"training run per cell (seed {SEED}; {slow['steps']} env steps on slow with {slow['config']}, "
        f"{fast['steps']} on fast with {fast['config']}). This invocation trained the runs missing from",
        f"{rec['work']} {trained(rec)}"]


TABLES = {"qtable": qtable_table, "dqn": dqn_table, "pqn": pqn_table}
TABLE_READS = {"qtable": ["qtable"], "dqn": ["dqn"], "pqn": ["pqn", "dqn"]}  # the records each table reads


def load_record(root, learner):
    """The record of `learner`'s last ship under `root`, or None when it has none."""
    try:
        with open(os.path.join(root, learner.results, "runs.json")) as f:
            return json.load(f)
    except FileNotFoundError:
        return None


def save_record(root, learner, record):
    path = os.path.join(root, learner.results, "runs.json")
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as f:
        json.dump(record, f, indent=1)
        f.write("\n")


def write_tables(root, records, names):
    """table.md of each learner in `names` (its table may read another learner's record)."""
    for name in names:
        for other, record in records.items():
            if record is None and other in TABLE_READS[name]:
                sys.exit(f"ship.py: the {name} table needs {BY_NAME[other].results}/runs.json under {root}")
        path = os.path.join(root, BY_NAME[name].results, "table.md")
        with open(path, "w") as f:
            f.write("\n".join(TABLES[name](records)) + "\n")


def check_sidecars(root, records):
    """Every shipped policy's sidecar is the one its record renders (refuses a drifted record)."""
    stale = []
    for learner in LEARNERS:
        for run in records[learner.name]["runs"]:
            if run["shipped"]:
                path = os.path.join(root, "policies", f"{run['scenario']}-{learner.name}.json")
                with open(path) as f:
                    if f.read() != sidecar(learner, records[learner.name], run):
                        stale.append(path)
    return stale


# ---------------------------------------------------------------------------------------------


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fresh", choices=["1", "learners", "0"], default=os.environ.get("FRESH", "1"),
                        help="1: everything from nothing; learners: the learners from nothing, the "
                             "distillation kept; 0: reuse every run whose key matches (default $FRESH or 1)")
    parser.add_argument("--tables-only", action="store_true",
                        help="train and evaluate nothing: rewrite every table from the runs.json records")
    parser.add_argument("--learners", nargs="+", choices=list(BY_NAME), default=list(BY_NAME))
    parser.add_argument("--steps", type=int, help="smoke run: every run this many env steps (needs --root)")
    parser.add_argument("--episodes", type=int, default=EPISODES, help="held-out episodes per evaluation")
    parser.add_argument("--root", default=REPO, help="where run folders, policies and results go")
    args = parser.parse_args()
    root = os.path.abspath(args.root)
    smoke = root != REPO
    if (args.steps or args.episodes != EPISODES) and not smoke:
        parser.error("--steps and --episodes change what is shipped: give them a --root of their own")
    os.chdir(REPO)

    names = args.learners
    if args.tables_only:
        records = {learner.name: load_record(root, learner) for learner in LEARNERS}
        write_tables(root, records, names)
        standing.write(records, os.path.join(root, "data/study/results/ship/standing.md"))
        stale = check_sidecars(root, records)
        for path in stale:
            print(f"differs from its record: {path}", file=sys.stderr)
        sys.exit(1 if stale else 0)

    if args.fresh in ("1", "learners"):
        # From nothing: no run folder of an earlier code is reused.
        for name in names:
            shutil.rmtree(os.path.join(root, "data/runs/ship", name), ignore_errors=True)
        if args.fresh == "1" and not smoke:
            # The distillation too: its labels and students depend on the planner, the simulator and
            # the supervised fit alone, none of which a learner's preset touches.
            shutil.rmtree("data/runs/distill-study", ignore_errors=True)
            for path in os.listdir("data/study/results/distill-study"):
                if path.endswith(".json"):
                    os.remove(os.path.join("data/study/results/distill-study", path))
    binary = os.environ.get("EVASION_BIN")
    if not binary:
        subprocess.run(["cargo", "build", "--release", "--locked"], check=True)
        binary = os.path.join(REPO, "target/release/evasion")
    version, code_digest = code_version(), code_version("--digest")

    start = time.time()
    wall = ["| step | wall s |", "|---|---|"]

    def step(script):
        t0 = time.time()
        subprocess.run([f"data/study/{script}"], check=True)
        wall.append(f"| data/study/{script} | {int(time.time() - t0)} |")

    if not smoke:
        # First: a learner guided by a distilled student (`Run.guide`) learns from this code's.
        step("distill.sh")
    records = {}
    for learner in LEARNERS:
        if learner.name not in names:
            records[learner.name] = load_record(root, learner)
            continue
        t0 = time.time()
        record = ship_learner(learner, binary, root, version, code_digest, args.steps, args.episodes)
        records[learner.name] = record
        save_record(root, learner, record)
        os.makedirs(os.path.join(root, "policies"), exist_ok=True)
        for run in record["runs"]:
            if run["shipped"]:
                policy = os.path.join(root, "policies", f"{run['scenario']}-{learner.name}")
                shutil.copyfile(os.path.join(root, record["work"], run["name"], "policy.bin"), policy + ".bin")
                with open(policy + ".json", "w") as f:
                    f.write(sidecar(learner, record, run))
        wall.append(f"| data/study/ship.py {learner.name} | {int(time.time() - t0)} |")
    write_tables(root, records, names)
    print("\n".join(open(os.path.join(root, BY_NAME[n].results, "table.md")).read() for n in names))
    if smoke:
        return
    step("transfer.sh")
    standing.write(records, "data/study/results/ship/standing.md")
    subprocess.run([sys.executable, "data/study/sync_tables.py"], check=True)
    with open("data/study/results/ship/wall.md", "w") as f:
        f.write("\n".join(wall) + "\n")
        f.write(f"| all | {int(time.time() - start)} |\n\n")
        f.write(f"data/study/ship.py (--fresh {args.fresh}) on {len(os.sched_getaffinity(0))} cores, code {version}.\n")
    print(open("data/study/results/ship/wall.md").read())


if __name__ == "__main__":
    main()
