#!/usr/bin/env python3
"""An independent client for evasion's MCAP files: Foxglove's `mcap` and `mcap-ros2-support`
packages decode every message through the schemas embedded in the file, and the values are
checked against the CSV trajectory (and its .meta.json sidecar) of the same episode.

    python tests/mcap_read.py --mcap FILE.mcap --csv EPISODE0.csv --episodes N

Episode 0 of FILE.mcap must be the episode of EPISODE0.csv. Exits non-zero with the first
mismatch. Run by tests/mcap_python.rs; set up with scripts/py-test-env.sh.
"""

import argparse
import csv
import json
import math
import sys
from collections import Counter, defaultdict
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages

EPOCH_NS = 10**18


def close(a, b, tol=1e-9):
    return abs(a - b) <= tol * max(1.0, abs(a), abs(b))


def check(cond, what):
    if not cond:
        raise AssertionError(what)


def stamp_ns(header):
    return header.stamp.sec * 10**9 + header.stamp.nanosec


def yaw_of(q):
    check(q.x == 0.0 and q.y == 0.0, "planar orientation")
    return 2.0 * math.atan2(q.z, q.w)


def same_angle(a, b):
    d = (a - b + math.pi) % (2 * math.pi) - math.pi
    return abs(d) < 1e-9


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--mcap", required=True)
    ap.add_argument("--csv", required=True)
    ap.add_argument("--episodes", type=int, required=True)
    args = ap.parse_args()

    rows = list(csv.DictReader(open(args.csv)))
    meta = json.loads(Path(args.csv).with_suffix(".meta.json").read_text())
    n = meta["n"]
    frames = ["evader"] + [f"pursuer_{i}" for i in range(1, n + 1)]
    L, c, rho0 = meta["L"], meta["c"], meta["rho0"]

    # The raw reader: header profile, summary statistics, metadata records.
    with open(args.mcap, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        check(header.profile == "ros2", f"profile {header.profile!r}")
        summary = reader.get_summary()
        check(summary is not None and summary.statistics is not None, "summary and statistics")
        total = summary.statistics.message_count
        schemas = {s.name: s.encoding for s in summary.schemas.values()}
        check(set(schemas.values()) == {"ros2msg"}, f"schema encodings {schemas}")
        for ch in summary.channels.values():
            check(ch.message_encoding == "cdr", ch.topic)
            check("offered_qos_profiles" in ch.metadata, ch.topic)
        for ci in summary.chunk_indexes:
            check(ci.compression == "zstd", f"chunk compression {ci.compression}")
        metadata = list(reader.iter_metadata())
        rosbag2 = [m for m in metadata if m.name == "rosbag2"]
        check(len(rosbag2) == 1 and rosbag2[0].metadata["ROS_DISTRO"] == "jazzy", "rosbag2 record")
        check(rosbag2[0].metadata["serialized_metadata"].startswith("version: 9\n"), "version 9")
        check(sum(m.name == "evasion_episode" for m in metadata) == args.episodes, "episode records")

    # Decode everything through the embedded schemas.
    by_topic = defaultdict(list)
    decoded = 0
    for m in read_ros2_messages(args.mcap):
        by_topic[m.channel.topic].append(m)
        decoded += 1
        h = getattr(m.ros_msg, "header", None)
        if h is not None:
            check(stamp_ns(h) == m.log_time_ns, f"{m.channel.topic}: header.stamp is the log time")
    check(decoded == total, f"decoded {decoded} of {total} messages")

    # Episode boundaries.
    eps = [m.ros_msg for m in by_topic["/episode"]]
    check(len(eps) == 2 * args.episodes, f"{len(eps)} /episode messages")
    for k in range(args.episodes):
        start, end = eps[2 * k], eps[2 * k + 1]
        check(start.event == 0 and end.event == 1 and start.episode == end.episode == k, "events")
        check(start.outcome == "" and end.outcome in ("captured", "escaped", "timeout"), "outcome")
        check(start.scenario == meta["scenario"] and start.policy == meta["evader"], "labels")
        check(start.pursuers == n and start.arena_half_width == L, "scenario facts")
        check(start.capture_radius == c and start.influence_radius == rho0, "radii")
    e0s, e0 = eps[0], eps[1]
    check(e0s.seed == meta["seed"], "seed")
    check(e0.outcome == meta["outcome"], f"outcome {e0.outcome} vs {meta['outcome']}")
    check(e0.steps == meta["steps"] == len(rows) - 1, "steps")
    check(close(e0.survival_s, meta["survival_s"]), "survival")
    check(close(e0.closest_m, meta["closest_m"]), f"closest {e0.closest_m} vs {meta['closest_m']}")
    check(close(e0.episode_return, meta["episode_return"]), "return")
    start_ns = stamp_ns(e0s.header)
    check(start_ns == EPOCH_NS, "episode 0 starts at the epoch")
    if args.episodes > 1:
        check(stamp_ns(eps[2].header) >= stamp_ns(e0.header) + 10**9, "episodes do not overlap")

    states = len(rows)
    end0 = stamp_ns(e0.header)

    def in_ep0(msgs):
        return [m for m in msgs if m.log_time_ns <= end0]

    # Trajectory: /tf and odometry of episode 0 against the CSV.
    tfs = in_ep0(by_topic["/tf"])
    check(len(tfs) == states, f"{len(tfs)} /tf messages for {states} states")
    odoms = {f: in_ep0(by_topic[f"/{f}/odom"]) for f in frames}
    prefix = {"evader": "evader"} | {f"pursuer_{i}": f"p{i}" for i in range(1, n + 1)}
    last_yaw = {}
    for k, row in enumerate(rows):
        t_ns = start_ns + round(float(row["t"]) * 1e9)
        tf = tfs[k]
        check(tf.log_time_ns == t_ns, f"state {k}: time")
        check([t.child_frame_id for t in tf.ros_msg.transforms] == frames, "tf children")
        for j, fr in enumerate(frames):
            p = prefix[fr]
            x, y = float(row[f"{p}_x"]), float(row[f"{p}_y"])
            vx, vy = float(row[f"{p}_vx"]), float(row[f"{p}_vy"])
            tr = tf.ros_msg.transforms[j]
            check(tr.header.frame_id == "map", "parent frame")
            check(tr.transform.translation.x == x and tr.transform.translation.y == y,
                  f"state {k} {fr}: tf ({tr.transform.translation.x}, {tr.transform.translation.y}) vs ({x}, {y})")
            check(tr.transform.translation.z == 0.0, "z = 0")
            od = odoms[fr][k].ros_msg
            check(od.header.frame_id == "map" and od.child_frame_id == fr, "odom frames")
            pos = od.pose.pose.position
            check(pos.x == x and pos.y == y and pos.z == 0.0, f"state {k} {fr}: odom position")
            check(len(od.pose.covariance) == 36 and len(od.twist.covariance) == 36, "covariance")
            yaw = yaw_of(od.pose.pose.orientation)
            check(same_angle(yaw, yaw_of(tr.transform.rotation)), "tf and odom agree")
            speed = math.hypot(vx, vy)
            if speed > 1e-9:
                check(same_angle(yaw, math.atan2(vy, vx)), f"state {k} {fr}: heading = velocity")
            elif fr in last_yaw:
                check(same_angle(yaw, last_yaw[fr]), f"state {k} {fr}: heading kept at rest")
            last_yaw[fr] = yaw
            lin = od.twist.twist.linear
            check(close(math.hypot(lin.x, lin.y), speed), f"state {k} {fr}: speed")
            if speed > 1e-9:
                check(close(lin.x, speed) and abs(lin.y) < 1e-9 * max(1.0, speed), "body frame twist")

    # Rewards of episode 0.
    rewards = in_ep0(by_topic["/reward"])
    check(len(rewards) == states - 1, "one /reward per step")
    for k, row in enumerate(rows[1:], start=1):
        r = rewards[k - 1].ros_msg
        check(r.step == k and r.episode == 0 and r.action == int(row["action"]), f"step {k}: action")
        for name, col in [("r_g", "r_g"), ("r_v", "r_v"), ("r_c", "r_c"), ("r_ce", "r_ce"),
                          ("r_su", "r_su"), ("r_m", "r_m"), ("bias", "d"), ("total", "reward")]:
            check(getattr(r, name) == float(row[col]), f"step {k}: {name} {getattr(r, name)} vs {row[col]}")
        check(len(r.theta) == 5, "theta")
        check(r.terminated == (row["terminated"] == "true"), f"step {k}: terminated")
    check(rewards[-1].ros_msg.terminated, "the last step terminates")

    # Paths: decimated, and the last one of episode 0 ends where the episode ended.
    for j, fr in enumerate(frames):
        paths = in_ep0(by_topic[f"/{fr}/path"])
        check(0 < len(paths) < states, f"{fr}: {len(paths)} paths")
        last = paths[-1].ros_msg
        check(last.header.frame_id == "map", "path frame")
        p = prefix[fr]
        end = last.poses[-1].pose.position
        check(end.x == float(rows[-1][f"{p}_x"]) and end.y == float(rows[-1][f"{p}_y"]),
              f"{fr}: path ends at the final position")
        first = last.poses[0].pose.position
        check(first.x == float(rows[0][f"{p}_x"]) and first.y == float(rows[0][f"{p}_y"]),
              f"{fr}: path starts at the start")
        stamps = [stamp_ns(ps.header) for ps in last.poses]
        check(stamps == sorted(stamps), "path poses in time order")
        check(len(last.poses) <= states, "decimated trail")

    # Markers: the first array of each episode clears, then arena, evader (red), circles.
    markers = by_topic["/markers"]
    first = markers[0].ros_msg.markers
    check(first[0].action == 3, "DELETEALL first")
    kinds = Counter(mk.ns for mk in first[1:])
    check(kinds["arena"] == 1 and kinds["evader"] == 1, f"marker namespaces {kinds}")
    check(kinds["pursuers"] == kinds["capture_radius"] == kinds["influence_radius"] == n, "per pursuer")
    for mk in first[1:]:
        check(mk.action == 0 and mk.texture_resource == "" and mk.mesh_resource == "", "plain markers")
        check(mk.lifetime.sec == 0 and mk.lifetime.nanosec == 0, "forever")
        if mk.ns == "arena":
            check(mk.header.frame_id == "map" and mk.type == 4, "walls: line strip in map")
            check(sorted({(pt.x, pt.y) for pt in mk.points}) == sorted({(-L, -L), (L, -L), (L, L), (-L, L)}), "walls")
        elif mk.ns == "evader":
            check(mk.header.frame_id == "evader" and mk.frame_locked, "evader marker frame")
            check((mk.color.r, mk.color.g, mk.color.b) == (1.0, 0.0, 0.0), "the evader is red")
        elif mk.ns in ("capture_radius", "influence_radius"):
            radius = c if mk.ns == "capture_radius" else rho0
            check(mk.header.frame_id == f"pursuer_{mk.id}" and mk.frame_locked, "circle frame")
            check(all(close(math.hypot(pt.x, pt.y), radius) for pt in mk.points), f"{mk.ns} radius")
    clears = sum(m.ros_msg.markers[0].action == 3 for m in markers)
    check(clears == args.episodes, "one clear per episode")

    print(f"mcap_read: OK: {decoded} messages on {len(by_topic)} topics decoded, "
          f"{states} states of episode 0 match {args.csv}, {args.episodes} episodes")


if __name__ == "__main__":
    try:
        main()
    except AssertionError as e:
        print(f"mcap_read: FAILED: {e}", file=sys.stderr)
        sys.exit(1)
