#!/usr/bin/env bash
# The ROS 1 route of docs/recordings.md, run for real: a rollout's MCAP bag, converted to a ROS 1
# bag by rosbags, played with `rosbag play --clock` into Rviz 1 on the shipped configuration under
# Xvfb, and a screenshot of the screen at the end of the episode. tests/it/rviz_ros1.rs then checks
# the counts and the picture; this script only runs the route and stops what it started, by PID.
#
#   tests/rviz_ros1/run.sh EVASION_BINARY ROSBAGS_CONVERT RVIZ_CONFIG SCRATCH_DIR
#
# Writes in SCRATCH_DIR: r.mcap, r.csv (+ r.meta.json) of `evasion rollout --scenario slow-3
# --evader planner --seed 3`, r.bag, info.yaml (`rosbag info --yaml`), decoded.txt (every message
# of r.bag read back by Debian's rosbag: counts per topic, the last /reward and /episode), shot.ppm
# and shot.png (the whole 1400x1000 screen), and the logs of Xvfb, roscore, rviz and rosbag play.
#
# Exit 77: a tool is missing (Debian: rviz ros-core python3-rosbag xvfb x11-apps netpbm; .ci/run
# installs them); the caller decides whether that is a failure.
set -euo pipefail
usage="usage: run.sh EVASION_BINARY ROSBAGS_CONVERT RVIZ_CONFIG SCRATCH_DIR"
exe=${1:?$usage}
convert=${2:?$usage}
config=${3:?$usage}
scratch=${4:?$usage}
ms() { echo $(( $(date +%s%N) / 1000000 )); }

missing=
for tool in rviz roscore rosparam rosbag Xvfb xwd xwdtopnm pamdepth pnmtopng; do
  command -v "$tool" >/dev/null 2>&1 || missing="$missing $tool"
done
# The python the ROS tools run with (Debian's, not a venv's or pyenv's), for rosgraph and rosbag.
ros_python=$(sed -n '1s/^#!//p' "$(command -v rosparam || echo /dev/null)")
"${ros_python:-false}" -c 'import rosgraph, rosbag' >/dev/null 2>&1 || missing="$missing python3-rosbag"
[ -x "$convert" ] || missing="$missing $convert"
if [ -n "$missing" ]; then
  echo "rviz-ros1: missing$missing (apt-get install rviz ros-core python3-rosbag xvfb x11-apps netpbm; rosbags from tests/mcap_requirements.txt)"
  exit 77
fi

mkdir -p "$scratch"
scratch=$(cd "$scratch" && pwd)
config=$(cd "$(dirname "$config")" && pwd)/$(basename "$config")
cd "$scratch"
pids=()
stop() {
  # The newest first: rviz, then roscore (SIGINT: it stops its rosmaster and rosout), then Xvfb.
  for ((i = ${#pids[@]} - 1; i >= 0; i--)); do
    kill -INT "${pids[i]}" 2>/dev/null || true
    for _ in $(seq 1 50); do kill -0 "${pids[i]}" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "${pids[i]}" 2>/dev/null || true
  done
}
trap stop EXIT
t0=$(ms)

"$exe" rollout --scenario slow-3 --evader planner --seed 3 --out r.csv --mcap r.mcap
"$convert" --src r.mcap --dst r.bag --src-typestore ros2_humble --dst-typestore ros1_noetic
rosbag info --yaml r.bag > info.yaml
# Every message decoded by Debian's rosbag through the definitions the converted bag carries
# (evasion_msgs are ours, so that is the only place a ROS 1 reader can find them).
"$ros_python" - r.bag > decoded.txt <<'PY'
import collections, sys
import rosbag
counts = collections.Counter()
last = {}
with rosbag.Bag(sys.argv[1]) as bag:
    for topic, msg, _ in bag.read_messages():
        counts[topic] += 1
        last[topic] = msg
for topic in sorted(counts):
    print(f"count {topic} {counts[topic]}")
r, e = last["/reward"], last["/episode"]
print(f"reward {r.step} {r.total!r}")
print(f"episode {e.scenario} {e.policy} {e.seed} {e.outcome} {e.steps}")
PY
t_bag=$(ms)
echo "rviz-ros1: r.bag converted in $((t_bag - t0)) ms"

# A display and a ROS master of this run's own, so nothing else on the machine is touched.
exec 3> display
Xvfb -displayfd 3 -screen 0 1400x1000x24 -nolisten tcp > xvfb.log 2>&1 &
pids+=($!)
exec 3>&-
for _ in $(seq 1 100); do [ -s display ] && break; sleep 0.1; done
[ -s display ] || { echo "Xvfb gave no display:" >&2; cat xvfb.log >&2; exit 1; }
export DISPLAY=:$(cat display)
port=$("$ros_python" -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
export ROS_MASTER_URI=http://127.0.0.1:$port ROS_IP=127.0.0.1 ROS_HOME=$scratch/ros
roscore -p "$port" > roscore.log 2>&1 &
pids+=($!)
for _ in $(seq 1 100); do rosparam set use_sim_time true 2>/dev/null && break; sleep 0.2; done
[ "$(rosparam get use_sim_time)" = true ] || { echo "roscore did not start:" >&2; cat roscore.log >&2; exit 1; }

rviz -d "$config" > rviz.log 2>&1 &
rviz_pid=$!
pids+=("$rviz_pid")
# Play only once Rviz listens to every topic it draws: the walls are sent at the episode's start
# (and then every 60 s), and a message sent before its subscriber exists is gone.
wanted=$(sed -n 's/^ *\(Marker \)\{0,1\}Topic: \(\/.*\)$/\2/p' "$config" | sort -u)
for _ in $(seq 1 300); do
  kill -0 "$rviz_pid" 2>/dev/null || { echo "rviz exited:" >&2; cat rviz.log >&2; exit 1; }
  listening=$("$ros_python" -c '
import rosgraph
_, subs, _ = rosgraph.Master("/rviz_ros1_test").getSystemState()
print("\n".join(t for t, nodes in subs if any(n.startswith("/rviz") for n in nodes)))' 2>/dev/null || true)
  left=$(comm -23 <(echo "$wanted") <(echo "$listening" | sort -u))
  [ -z "$left" ] && break
  sleep 0.2
done
[ -z "$left" ] || { echo "rviz never subscribed to: $left" >&2; cat rviz.log >&2; exit 1; }
t_rviz=$(ms)
echo "rviz-ros1: rviz subscribed to its $(echo "$wanted" | wc -l) topics after $((t_rviz - t_bag)) ms"

# 400 s of simulated time at 20x; /clock drives Rviz's time (use_sim_time).
rosbag play --clock --quiet --rate 20 r.bag > play.log 2>&1
t_play=$(ms)
echo "rviz-ros1: rosbag play done in $((t_play - t_rviz)) ms"
sleep 3  # a few frames for the last messages to be drawn (Rviz renders at 30 fps)
kill -0 "$rviz_pid" 2>/dev/null || { echo "rviz exited while the bag played:" >&2; cat rviz.log >&2; exit 1; }
xwd -root -silent > shot.xwd
xwdtopnm shot.xwd 2>/dev/null | pamdepth 255 > shot.ppm
pnmtopng -compression 9 shot.ppm > shot.png 2>/dev/null
rm shot.xwd
echo "rviz-ros1: screenshot shot.png ($(( $(ms) - t0 )) ms in all)"
