#!/usr/bin/env bash
# Run the first argument (a shell command) in the background, its output held in a file,
# while the second runs in the foreground; then print the first's output. Exit 1 if either
# failed, naming it. `make test` runs test/core under numpy 1.26 beside the realtime tests,
# which mostly wait on the wall clock.
set -u
held="$(mktemp)"
bash -c "$1" > "$held" 2>&1 &
background=$!
# Stopped early (Ctrl-C, a CI timeout): the background part goes too, and its output is shown.
trap 'kill -- -$background 2>/dev/null || kill $background 2>/dev/null; cat "$held"; rm -f "$held"; exit 130' INT TERM
failed=()
bash -c "$2" || failed+=("$2 (exit $?)")
wait "$background" || failed+=("$1 (exit $?)")
trap - INT TERM
cat "$held"
rm -f "$held"
if [ "${#failed[@]}" -ne 0 ]; then
  for part in "${failed[@]}"; do echo "make test: FAILED part: $part" >&2; done
  exit 1
fi
