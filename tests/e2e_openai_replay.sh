#!/usr/bin/env bash
# `--vlm openai` against a real local OpenAI-compatible server (fake_vlm_server, on 127.0.0.1)
# completes an iteration end to end; replaying its directory with the server gone gives the same
# candidates; the API key appears nowhere in the run directory or the logs.
set -euo pipefail
build="$1"
work="$(mktemp -d)"
server_pid=""
cleanup() {
  [ -n "$server_pid" ] && kill "$server_pid" 2>/dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT
export XDG_CACHE_HOME="$work/cache"
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
key="sk-elemental-test-$$-secret"
FAKE_VLM_KEY="$key" "$build/fake_vlm_server" --port "$port" --require-key --exit-after-s 600 2> "$work/server.log" &
server_pid=$!
for _ in $(seq 50); do
  python3 -c "import socket; socket.create_connection(('127.0.0.1', $port), 0.2)" 2>/dev/null && break
  sleep 0.1
done
args=(--task cartpole --iterations 2 --samples 2 --irl-iterations 1 --policy-epochs 5 --seed 3)
OPENAI_BASE_URL="http://127.0.0.1:$port/v1" OPENAI_API_KEY="$key" \
  "$build/elemental" run "${args[@]}" --vlm openai --out "$work/live" > "$work/live.log" 2>&1
kill "$server_pid"; wait "$server_pid" 2>/dev/null || true; server_pid=""
grep -q '"backend": "openai' "$work/live/summary.json" || { echo "live run did not use the openai backend"; exit 1; }
"$build/elemental" run "${args[@]}" --vlm "replay:$work/live" --out "$work/replayed" > "$work/replayed.log" 2>&1
for f in iter_0/replies.json iter_1/replies.json iter_0/sample_0/attempt_0/source.cpp iter_0/sample_1/attempt_0/source.cpp; do
  cmp "$work/live/$f" "$work/replayed/$f" || { echo "replay differs: $f"; exit 1; }
done
if grep -rq -- "$key" "$work/live" "$work/replayed" "$work/live.log" "$work/replayed.log"; then
  echo "the API key leaked into the run directory or a log"; exit 1
fi
echo "openai run and its replay agree; the key appears nowhere"
