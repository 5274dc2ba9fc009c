#!/usr/bin/env bash
# Requests per second and latency of `taihri serve` against the same requests through `taihri run`
# started once per request (a shell loop, as a first script would), on the demo frames.
#
# Usage: bench/serve_vs_run.sh [REQUESTS] [CLIENTS]
#   REQUESTS  requests per configuration (default 100)
#   CLIENTS   concurrent clients for the served run (default 4; the served run with one client is
#             measured too)
# Environment: TAIHRI (default build/bin/taihri), MODEL (default apps/demo/taihri-demo-q8.taihri),
# THREADS (kernel threads per session, default 1), PARALLEL (serve --parallel, default 2).
# Prints one table row per configuration: requests, seconds, requests/s, p50 and p99 latency (ms).
set -euo pipefail
cd "$(dirname "$0")/.."
usage() { awk 'NR > 1 && !/^#/ { exit } NR > 1 { sub(/^# ?/, ""); print }' "$0"; }
if [ "${1:-}" = "-h" ] || [ "${1:-}" = "--help" ]; then usage; exit 0; fi
REQUESTS="${1:-100}"
CLIENTS="${2:-4}"
TAIHRI="${TAIHRI:-build/bin/taihri}"
MODEL="${MODEL:-apps/demo/taihri-demo-q8.taihri}"
THREADS="${THREADS:-1}"
PARALLEL="${PARALLEL:-2}"
for tool in curl python3; do
  command -v "$tool" >/dev/null || { echo "serve_vs_run: needs $tool" >&2; exit 1; }
done
[ -x "$TAIHRI" ] || { echo "serve_vs_run: no taihri binary at $TAIHRI (build it, or set TAIHRI)" >&2; exit 1; }
[ -f "$MODEL" ] || { echo "serve_vs_run: no model at $MODEL" >&2; exit 1; }
case "$REQUESTS$CLIENTS" in *[!0-9]*) usage >&2; exit 2 ;; esac

work="$(mktemp -d)"
server=""
cleanup() { [ -n "$server" ] && kill "$server" 2>/dev/null; rm -rf "$work"; }
trap cleanup EXIT

images=(apps/demo/images/frame0.png apps/demo/images/frame1.png apps/demo/images/frame2.png apps/demo/images/frame3.png)
request='{"intrinsics": {"fx": 976.783, "cx": 441.041, "cy": 321.067}, "prompt": "Shake my right hand."}'
now_ms() { date +%s%3N; }

# Latencies (ms, one per line) in $1 -> "requests seconds rps p50 p99" given the wall time $2 (ms).
summary() {
  python3 - "$1" "$2" <<'PY'
import sys
lat = sorted(float(x) for x in open(sys.argv[1]) if x.strip())
wall = float(sys.argv[2]) / 1000
pick = lambda q: lat[min(len(lat) - 1, int(q * len(lat)))]
print(f"{len(lat)} {wall:.2f} {len(lat) / wall:.1f} {pick(0.5):.1f} {pick(0.99):.1f}")
PY
}

row() { printf '| %s | %s |\n' "$1" "$(echo "$2" | tr ' ' '|' | sed 's/|/ | /g')"; }

echo "| configuration | requests | seconds | requests/s | p50 ms | p99 ms |"
echo "|---|---|---|---|---|---|"

# taihri run once per request: model load, one request, exit.
: > "$work/run.txt"
start="$(now_ms)"
for ((i = 0; i < REQUESTS; i++)); do
  t0="$(now_ms)"
  "$TAIHRI" run --model "$MODEL" --threads "$THREADS" --image "${images[$((i % 4))]}" \
    --fx 976.783 --cx 441.041 --cy 321.067 --prompt "Shake my right hand." > /dev/null
  echo $(($(now_ms) - t0)) >> "$work/run.txt"
done
row "taihri run in a loop (one process per request)" "$(summary "$work/run.txt" $(($(now_ms) - start)))"

"$TAIHRI" serve --model "$MODEL" --port 0 --threads "$THREADS" --parallel "$PARALLEL" 2> "$work/serve.log" &
server=$!
for _ in $(seq 100); do grep -q "listening on" "$work/serve.log" && break; sleep 0.1; done
url="$(sed -n 's/.*listening on \(http[^ ]*\).*/\1/p' "$work/serve.log")"
[ -n "$url" ] || { echo "serve_vs_run: the server did not start:" >&2; cat "$work/serve.log" >&2; exit 1; }

served() {
  local clients="$1" out="$work/served-$1.txt"
  : > "$out"
  local start pids=()
  start="$(now_ms)"
  for ((c = 0; c < clients; c++)); do
    (
      for ((i = c; i < REQUESTS; i += clients)); do
        curl -s -o /dev/null -w '%{time_total}\n' -F "image=@${images[$((i % 4))]}" -F "request=$request" \
          "$url/v1/keypoints" | awk '{ printf "%.1f\n", $1 * 1000 }'
      done
    ) >> "$out" &
    pids+=($!)
  done
  wait "${pids[@]}"
  summary "$out" $(($(now_ms) - start))
}
row "taihri serve --parallel $PARALLEL, 1 client (curl)" "$(served 1)"
row "taihri serve --parallel $PARALLEL, $CLIENTS clients (curl)" "$(served "$CLIENTS")"
