#!/usr/bin/env python3
"""A second independent client for evasion's MCAP files: `rosbags` (pure Python, its own MCAP
reader and CDR deserializer) reads the file and deserializes every standard-typed message with
the *ROS 2 Humble* typestore that ships with rosbags (`get_typestore(Stores.ROS2_HUMBLE)`), that
is, with rosbags' own copies of the message definitions, not the schemas embedded in the file.
The values are checked against the CSV trajectory (and its .meta.json sidecar) of episode 0.

    python tests/mcap_rosbags.py --mcap FILE.mcap --csv EPISODE0.csv --episodes N

The file is read twice:
  1. as a raw storage file (`rosbags.rosbag2.Reader(FILE.mcap)`: channels, schemas, chunk
     indexes and statistics of the file itself);
  2. as a rosbag2 bag directory: a temporary directory holding the .mcap and a metadata.yaml made
     from the file's own `rosbag2` metadata record (`serialized_metadata` under the root key
     `rosbag2_bagfile_information`, which is what rosbag2 writes to metadata.yaml), so rosbags'
     DirectoryReader checks the topic list, types, QoS and counts that rosbag2 would see.
The metadata record is found with a small MCAP record parser below (footer -> summary ->
metadata index -> metadata record), independent of the `mcap` package.

Exits non-zero with the first mismatch. Run by tests/mcap_python.rs.
"""

import argparse
import csv
import json
import math
import shutil
import struct
import sys
import tempfile
from collections import Counter, defaultdict
from pathlib import Path

from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore, get_types_from_msg

EPOCH_NS = 10**18
STORE = Stores.ROS2_HUMBLE
STANDARD = {
    "tf2_msgs/msg/TFMessage",
    "nav_msgs/msg/Odometry",
    "nav_msgs/msg/Path",
    "visualization_msgs/msg/MarkerArray",
}
MAGIC = b"\x89MCAP0\r\n"


def check(cond, what):
    if not cond:
        raise AssertionError(what)


def close(a, b, tol=1e-9):
    return abs(a - b) <= tol * max(1.0, abs(a), abs(b))


def stamp_ns(header):
    return header.stamp.sec * 10**9 + header.stamp.nanosec


def yaw_of(q):
    check(q.x == 0.0 and q.y == 0.0, "planar orientation")
    check(close(q.z * q.z + q.w * q.w, 1.0), "unit quaternion")
    return 2.0 * math.atan2(q.z, q.w)


def mcap_metadata_records(path):
    """{name: {key: value}} of every MCAP metadata record, through the summary's metadata index."""
    data = Path(path).read_bytes()
    check(data[:8] == MAGIC and data[-8:] == MAGIC, "MCAP magic")
    # Footer: opcode 0x02, length 20, summary_start, summary_offset_start, summary_crc.
    footer = data[-8 - 29 : -8]
    op, length, summary_start, _, _ = struct.unpack("<BQQQI", footer)
    check(op == 0x02 and length == 20, "footer record")
    check(summary_start > 0, "the file has a summary section")
    records = {}
    pos = summary_start
    end = len(data) - 8 - 29
    while pos < end:
        op, length = struct.unpack_from("<BQ", data, pos)
        body = pos + 9
        if op == 0x0D:  # metadata index: offset, length, name
            offset, mlen = struct.unpack_from("<QQ", data, body)
            mop, mrec_len = struct.unpack_from("<BQ", data, offset)
            check(mop == 0x0C and mrec_len + 9 == mlen, "metadata index points at a metadata record")
            p = offset + 9
            (nlen,) = struct.unpack_from("<I", data, p)
            name = data[p + 4 : p + 4 + nlen].decode()
            p += 4 + nlen
            (maplen,) = struct.unpack_from("<I", data, p)
            p += 4
            stop = p + maplen
            kv = {}
            while p < stop:
                (kl,) = struct.unpack_from("<I", data, p)
                k = data[p + 4 : p + 4 + kl].decode()
                p += 4 + kl
                (vl,) = struct.unpack_from("<I", data, p)
                v = data[p + 4 : p + 4 + vl].decode()
                p += 4 + vl
                kv[k] = v
            records.setdefault(name, []).append(kv)
        pos = body + length
    return records


def read_all(path, typestore):
    """(reader facts, {topic: [(log_time, connection, rawdata)]}) through rosbags' Reader."""
    by_topic = defaultdict(list)
    with Reader(path) as reader:
        facts = {
            "start": reader.start_time,
            "end": reader.end_time,
            "count": reader.message_count,
            "topics": {t: (i.msgtype, i.msgcount) for t, i in reader.topics.items()},
            "connections": list(reader.connections),
        }
        for conn, t, raw in reader.messages():
            by_topic[conn.topic].append((t, conn, raw))
    return facts, by_topic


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
    prefix = {"evader": "evader"} | {f"pursuer_{i}": f"p{i}" for i in range(1, n + 1)}
    states = len(rows)

    typestore = get_typestore(STORE)

    # 1. The raw .mcap.
    facts, by_topic = read_all(Path(args.mcap), typestore)
    expected_types = {"/tf": "tf2_msgs/msg/TFMessage", "/markers": "visualization_msgs/msg/MarkerArray",
                      "/reward": "evasion_msgs/msg/StepReward", "/episode": "evasion_msgs/msg/EpisodeInfo"}
    for f in frames:
        expected_types[f"/{f}/odom"] = "nav_msgs/msg/Odometry"
        expected_types[f"/{f}/path"] = "nav_msgs/msg/Path"
    got_types = {t: ty for t, (ty, _) in facts["topics"].items()}
    check(got_types == expected_types, f"topics and types {got_types}")
    for conn in facts["connections"]:
        check(conn.ext.serialization_format == "cdr", f"{conn.topic}: cdr")
        check(len(conn.ext.offered_qos_profiles) == 1, f"{conn.topic}: one offered QoS profile")
    counts = {t: len(m) for t, m in by_topic.items()}
    check(counts == {t: c for t, (_, c) in facts["topics"].items()},
          f"messages read {counts} vs the file's counts {facts['topics']}")
    check(sum(counts.values()) == facts["count"], "total message count")

    # Custom types: registered from the definitions the file carries (the only place they exist).
    custom = {}
    for conn in facts["connections"]:
        if conn.msgtype.startswith("evasion_msgs/") and conn.msgtype not in custom:
            # ros2msg: the type's own text, then "=====...\nMSG: pkg/Type" sections of its
            # dependencies, which are standard types the typestore has.
            own = conn.msgdef.data.split("\n" + "=" * 80)[0]
            custom.update(get_types_from_msg(own, conn.msgtype))
    typestore.register(custom)

    decoded = defaultdict(list)  # topic -> [(log_time, msg)]
    standard_count = 0
    for topic, msgs in by_topic.items():
        for t, conn, raw in msgs:
            msg = typestore.deserialize_cdr(raw, conn.msgtype)
            decoded[topic].append((t, msg))
            if conn.msgtype in STANDARD:
                standard_count += 1
            h = getattr(msg, "header", None)
            if h is not None:
                check(stamp_ns(h) == t, f"{topic}: header.stamp {stamp_ns(h)} is the log time {t}")
            # Serialize again with Humble's definitions: the same bytes.
            if conn.msgtype in STANDARD:
                again = typestore.serialize_cdr(msg, conn.msgtype)
                check(bytes(again) == bytes(raw), f"{topic}: re-serialized bytes differ")

    # Episodes and the time range.
    eps = [m for _, m in decoded["/episode"]]
    check(len(eps) == 2 * args.episodes, f"{len(eps)} /episode messages")
    check([e.event for e in eps] == [0, 1] * args.episodes, "start/end events")
    check([e.episode for e in eps] == [k // 2 for k in range(2 * args.episodes)], "episode indexes")
    start0, end0 = stamp_ns(eps[0].header), stamp_ns(eps[1].header)
    check(start0 == EPOCH_NS, "episode 0 starts at the epoch")
    check(end0 == EPOCH_NS + round(float(rows[-1]["t"]) * 1e9), "episode 0 ends at the CSV's last time")
    last = stamp_ns(eps[-1].header)
    all_times = [t for msgs in by_topic.values() for t, _, _ in msgs]
    check(min(all_times) == EPOCH_NS and max(all_times) == last, "messages lie within the episodes")
    check(facts["start"] == EPOCH_NS, f"reader start_time {facts['start']}")
    check(facts["end"] == last + 1, f"reader end_time {facts['end']} (last message + 1 ns)")
    check(eps[1].steps == meta["steps"] == states - 1 and eps[1].outcome == meta["outcome"], "episode 0 end")

    # Counts per topic: every state, every step, and per-episode publications.
    tf_all = decoded["/tf"]
    total_states = sum(e.steps + 1 for e in eps[1::2])
    check(len(tf_all) == total_states, f"{len(tf_all)} /tf for {total_states} states")
    for f in frames:
        check(len(decoded[f"/{f}/odom"]) == total_states, f"/{f}/odom count")
        check(len(decoded[f"/{f}/path"]) == len(decoded["/evader/path"]), f"/{f}/path count")
    check(len(decoded["/reward"]) == total_states - args.episodes, "one /reward per step")
    check(len(decoded["/markers"]) >= args.episodes, "markers every episode")

    # The frame tree: map -> evader, map -> pursuer_i, in every /tf message, and nothing else.
    edges = Counter()
    for t, tf in tf_all:
        check([x.child_frame_id for x in tf.transforms] == frames, "tf children")
        for x in tf.transforms:
            check(stamp_ns(x.header) == t, "transform stamp is the log time")
            edges[(x.header.frame_id, x.child_frame_id)] += 1
    check(set(edges) == {("map", f) for f in frames}, f"frame tree {sorted(edges)}")
    parents = {c: p for p, c in edges}
    check(len(parents) == len(frames) and "map" not in parents, "a tree rooted at map")

    # Episode 0 against the CSV: positions exactly, velocities to rounding.
    def ep0(topic):
        return [(t, m) for t, m in decoded[topic] if t <= end0]

    tfs = ep0("/tf")
    odoms = {f: ep0(f"/{f}/odom") for f in frames}
    check(len(tfs) == states, f"{len(tfs)} /tf in episode 0 for {states} CSV rows")
    by_time = {}
    for k, row in enumerate(rows):
        t_ns = EPOCH_NS + round(float(row["t"]) * 1e9)
        check(tfs[k][0] == t_ns, f"state {k}: /tf time")
        for j, fr in enumerate(frames):
            p = prefix[fr]
            x, y = float(row[f"{p}_x"]), float(row[f"{p}_y"])
            vx, vy = float(row[f"{p}_vx"]), float(row[f"{p}_vy"])
            by_time[(fr, t_ns)] = (x, y)
            tr = tfs[k][1].transforms[j].transform
            check((tr.translation.x, tr.translation.y, tr.translation.z) == (x, y, 0.0),
                  f"state {k} {fr}: /tf ({tr.translation.x}, {tr.translation.y}) vs CSV ({x}, {y})")
            ot, od = odoms[fr][k]
            check(ot == t_ns and od.child_frame_id == fr and od.header.frame_id == "map", "odom frames")
            pos = od.pose.pose.position
            check((pos.x, pos.y, pos.z) == (x, y, 0.0),
                  f"state {k} {fr}: odom ({pos.x}, {pos.y}) vs CSV ({x}, {y})")
            yaw = yaw_of(od.pose.pose.orientation)
            check(close(math.cos(yaw), math.cos(yaw_of(tr.rotation)), 1e-12)
                  and close(math.sin(yaw), math.sin(yaw_of(tr.rotation)), 1e-12), "tf and odom agree")
            # The twist is in the body frame: rotate it back to the world frame.
            lin = od.twist.twist.linear
            c, s = math.cos(yaw), math.sin(yaw)
            wx, wy = c * lin.x - s * lin.y, s * lin.x + c * lin.y
            tol = 1e-9 * max(1.0, math.hypot(vx, vy))
            check(abs(wx - vx) <= tol and abs(wy - vy) <= tol,
                  f"state {k} {fr}: velocity ({wx}, {wy}) vs CSV ({vx}, {vy})")
            check(lin.z == 0.0 and od.twist.twist.angular.x == 0.0 and od.twist.twist.angular.y == 0.0,
                  "planar twist")
            check(len(od.pose.covariance) == 36 and len(od.twist.covariance) == 36, "covariance")

    # Paths of episode 0: every pose is a recorded state of that agent, in time order, and the last
    # path runs from the first state to the last.
    for fr in frames:
        paths = ep0(f"/{fr}/path")
        check(len(paths) > 0, f"{fr}: paths")
        for t, path in paths:
            check(path.header.frame_id == "map", "path frame")
            stamps = [stamp_ns(ps.header) for ps in path.poses]
            check(stamps == sorted(stamps) and stamps[-1] == t, f"{fr}: path poses in time order")
            for ps in path.poses:
                pp = ps.pose.position
                want = by_time.get((fr, stamp_ns(ps.header)))
                check(want == (pp.x, pp.y), f"{fr}: path pose at {stamp_ns(ps.header)} {(pp.x, pp.y)} vs {want}")
        final = paths[-1][1].poses
        check(stamp_ns(final[0].header) == EPOCH_NS and stamp_ns(final[-1].header) == end0,
              f"{fr}: the last path spans the episode")

    # Markers: decoded with Humble's Marker; the first array clears; frames as documented.
    L, c_r, rho0 = meta["L"], meta["c"], meta["rho0"]
    marker_frames = set()
    for _, arr in decoded["/markers"]:
        for mk in arr.markers:
            marker_frames.add(mk.header.frame_id)
            if mk.action == 3:
                continue
            check(mk.action == 0, "ADD")
            if mk.ns in ("capture_radius", "influence_radius"):
                radius = c_r if mk.ns == "capture_radius" else rho0
                check(mk.frame_locked and all(close(math.hypot(p.x, p.y), radius) for p in mk.points),
                      f"{mk.ns} circle")
            elif mk.ns == "arena":
                check({(p.x, p.y) for p in mk.points} == {(-L, -L), (L, -L), (L, L), (-L, L)}, "walls")
    check(marker_frames <= {"map", *frames}, f"marker frames {marker_frames}")
    first = decoded["/markers"][0][1].markers
    check(first[0].action == 3, "DELETEALL first")

    # Rewards of episode 0 (custom type, through the file's own definition).
    rewards = ep0("/reward")
    check(len(rewards) == states - 1, "one /reward per step of episode 0")
    for k, (_, r) in enumerate(rewards, start=1):
        check(r.step == k and r.action == int(rows[k]["action"]) and r.total == float(rows[k]["reward"]),
              f"step {k}: reward")

    # 2. The bag directory, with metadata.yaml from the file's rosbag2 record.
    records = mcap_metadata_records(args.mcap)
    check(len(records.get("rosbag2", [])) == 1, "one rosbag2 metadata record")
    serialized = records["rosbag2"][0]["serialized_metadata"]
    check(records["rosbag2"][0]["ROS_DISTRO"] == "jazzy", "ROS_DISTRO")
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp, "bag")
        bag.mkdir()
        name = Path(args.mcap).name
        shutil.copyfile(args.mcap, bag / name)
        body = "".join("  " + line + "\n" if line else "\n" for line in serialized.splitlines())
        (bag / "metadata.yaml").write_text("rosbag2_bagfile_information:\n" + body)
        dfacts, dby_topic = read_all(bag, typestore)
    check({t: ty for t, (ty, _) in dfacts["topics"].items()} == expected_types, "metadata.yaml types")
    check({t: c for t, (_, c) in dfacts["topics"].items()} == counts,
          f"metadata.yaml counts {dfacts['topics']} vs the messages {counts}")
    check(dfacts["count"] == sum(counts.values()), "metadata.yaml message_count")
    check((dfacts["start"], dfacts["end"]) == (facts["start"], facts["end"]), "metadata.yaml time range")
    check({t: len(m) for t, m in dby_topic.items()} == counts, "bag directory messages")
    for t, msgs in dby_topic.items():
        check([raw for _, _, raw in msgs] == [raw for _, _, raw in by_topic[t]], f"{t}: same bytes")

    per_topic = ", ".join(f"{t} {counts[t]}" for t in sorted(counts))
    print(f"mcap_rosbags: OK: typestore {STORE.name} ({STORE.value}); {sum(counts.values())} messages "
          f"({standard_count} standard-typed deserialized and re-serialized byte-identical); "
          f"per topic: {per_topic}; time {facts['start']}..{facts['end'] - 1} ns; "
          f"{states} states of episode 0 match {Path(args.csv).name}; {args.episodes} episodes; "
          f"bag directory with metadata.yaml from serialized_metadata reads the same")


if __name__ == "__main__":
    try:
        main()
    except AssertionError as e:
        print(f"mcap_rosbags: FAILED: {e}", file=sys.stderr)
        sys.exit(1)
