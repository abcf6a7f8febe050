#!/usr/bin/env bash
# Run the first argument (a shell command) in the background, its output held in a file,
# while the second runs in the foreground; then print the first's output. Exit 1 if either
# failed, naming it. `make test` runs the realtime tests, which mostly wait on the wall clock,
# beside the rest.
set -u
held="$(mktemp)"
# Each part in a process group of its own (setsid), so that a stop reaches all of it (make,
# pytest, its workers); the shell waits with `wait`, which a signal interrupts (a foreground
# command would hold the trap back until it ended).
setsid bash -c "$1" > "$held" 2>&1 &
background=$!
setsid bash -c "$2" &
foreground=$!
# Stopped early (Ctrl-C, a CI timeout): both parts go, and the held output is shown.
trap 'kill -TERM -- -$foreground -$background 2>/dev/null; wait; cat "$held"; rm -f "$held"; exit 130' INT TERM
failed=()
wait "$foreground" || failed+=("$2 (exit $?)")
wait "$background" || failed+=("$1 (exit $?)")
trap - INT TERM
cat "$held"
rm -f "$held"
if [ "${#failed[@]}" -ne 0 ]; then
  for part in "${failed[@]}"; do echo "make test: FAILED part: $part" >&2; done
  exit 1
fi
