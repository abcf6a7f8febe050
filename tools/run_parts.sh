#!/usr/bin/env bash
# Run every argument as a shell command, each even when an earlier one failed; exit 1 if any
# failed, naming it. `make test` runs its parts through this so one green part never hides a
# red one.
set -u
failed=()
for part in "$@"; do
  bash -c "$part" || failed+=("$part (exit $?)")
done
if [ "${#failed[@]}" -ne 0 ]; then
  for part in "${failed[@]}"; do echo "make test: FAILED part: $part" >&2; done
  exit 1
fi
