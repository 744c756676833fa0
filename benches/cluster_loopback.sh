#!/usr/bin/env bash
# `heatseek index` on one machine against the cluster driver on loopback (issue 18):
#   single   heatseek index DIR --jobs 2                     (rayon, 2 threads)
#   1x2      --cluster (1 line) --process 0 --workers 2      (timely, in-process channels)
#   2x1      --cluster (2 lines), 2 processes x 1 worker      (timely over TCP on 127.0.0.1)
# Every run computes every descriptor (--no-cache). Repeats are interleaved; prints each
# run's wall clock and the median per configuration, then one 2x1 run's traffic (bytes
# each process sent and received), and checks that every index is byte-identical to the
# single-process one.
#
# usage: benches/cluster_loopback.sh [DIR] [REPEATS] [extra index flags...]
#   DIR defaults to $HEATSEEK_SHARED_DATA/poses (else ../shared/data/poses), REPEATS to 3.
set -euo pipefail
cd "$(dirname "$0")/.."
dir="${1:-${HEATSEEK_SHARED_DATA:-../shared/data}/poses}"
repeats="${2:-3}"
shift $(( $# > 2 ? 2 : $# )) || true
extra=("$@")
bin=target/release/heatseek
[ -x "$bin" ] || cargo build --release
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }
now() { date +%s.%N; }

run_single() {
  local t0; t0=$(now)
  "$bin" index "$dir" -o "$work/single.hsx" --no-cache --jobs 2 -q "${extra[@]}" >/dev/null
  echo "$(echo "$(now) - $t0" | bc) 0 0"
}

run_cluster() { # processes workers out
  local n=$1 w=$2 out=$3 hosts="$work/hosts$1" t0 i pids=()
  : > "$hosts"
  for ((i = 0; i < n; i++)); do echo "127.0.0.1:$(port)" >> "$hosts"; done
  t0=$(now)
  for ((i = n - 1; i >= 1; i--)); do
    "$bin" index "$dir" -o "$out" --no-cache -q --cluster "$hosts" --process "$i" --workers "$w" "${extra[@]}" >/dev/null &
    pids+=($!)
  done
  "$bin" index "$dir" -o "$out" --no-cache -q --cluster "$hosts" --process 0 --workers "$w" "${extra[@]}" >/dev/null
  for p in "${pids[@]}"; do wait "$p"; done
  echo "$(echo "$(now) - $t0" | bc) 0 0"
}

declare -A times
for ((r = 1; r <= repeats; r++)); do
  read -r t _ _ < <(run_single); times[single]+="$t "; echo "round $r single: ${t}s"
  read -r t _ _ < <(run_cluster 1 2 "$work/c12.hsx"); times[1x2]+="$t "
  cmp -s "$work/single.hsx" "$work/c12.hsx" || { echo "1x2: index differs" >&2; exit 1; }
  echo "round $r 1x2:    ${t}s"
  read -r t _ _ < <(run_cluster 2 1 "$work/c21.hsx"); times[2x1]+="$t "
  cmp -s "$work/single.hsx" "$work/c21.hsx" || { echo "2x1: index differs" >&2; exit 1; }
  echo "round $r 2x1:    ${t}s"
done
echo "== traffic of one 2x1 run (process 0 and process 1 text output)"
hosts="$work/hostsT"; printf '127.0.0.1:%s\n127.0.0.1:%s\n' "$(port)" "$(port)" > "$hosts"
"$bin" index "$dir" -o "$work/t.hsx" --no-cache -q --cluster "$hosts" --process 1 "${extra[@]}" | grep '^cluster:' &
"$bin" index "$dir" -o "$work/t.hsx" --no-cache -q --cluster "$hosts" --process 0 "${extra[@]}" | grep -E '^(cluster|indexed|vocabulary):'
wait
echo "== medians over $repeats interleaved round(s), load: $(cut -d' ' -f1-3 /proc/loadavg)"
for k in single 1x2 2x1; do
  echo "$k ${times[$k]}" | python3 -c '
import statistics, sys
k, *v = sys.stdin.read().split()
v = [float(x) for x in v]
runs = ", ".join("%.2f" % x for x in v)
print("%-7s median %.2f s  (runs: %s)" % (k, statistics.median(v), runs))'
done
echo "all indexes byte-identical to the single-process one"
