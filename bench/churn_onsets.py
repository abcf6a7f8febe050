"""Where a stale-input FAULT of `make churn` came from: per topic, around each onset.

For each onset of FAULT in a run's bag (``bench/graph_churn.py --keep DIR`` keeps the runs:
``DIR/run_<n>/bag``), the 0.6 s before it on the chain's topics: the largest gap between
consecutive header stamps (a sample never published, or dropped) and the largest lag of a log
(receive) time behind its stamp (a sample delivered late). A gap on a node's output with its
input on time says that node stood still; a lag with every stamp present says a queue was
worked through late.

Run: ``tools/with_env.sh .venv/bin/python bench/churn_onsets.py DIR/run_1/bag``.
"""

from __future__ import annotations

import sys

import numpy as np

CHAIN_TOPICS = ("/sim/ground_truth", "/joint_states", "/odom", "/joy", "/user_intent",
                "/epc/state", "/clock")
WINDOW_S = 0.6
FAULT = 3  # ElasticState.FAULT


def main(argv: list[str]) -> int:
    from epc_ros.bag.reader import BagReader

    if len(argv) != 1:
        print(__doc__.split("\n\n")[-1], file=sys.stderr)
        return 2
    rows: dict[str, list[tuple[float, float, object]]] = {}
    with BagReader(argv[0]) as reader:
        for record in reader.messages(list(CHAIN_TOPICS)):
            header = getattr(record.message, "header", None)
            stamp = (header.stamp.sec + header.stamp.nanosec * 1e-9 if header is not None
                     else record.message.clock.sec + record.message.clock.nanosec * 1e-9)
            rows.setdefault(record.topic, []).append(
                (record.log_time_ns * 1e-9, stamp, record.message))
    onsets, was_fault = [], False
    for _, stamp, message in rows.get("/epc/state", []):
        is_fault = message.mode == FAULT
        if is_fault and not was_fault:
            onsets.append((stamp, message.fault_reason))
        was_fault = is_fault
    print(f"{len(onsets)} FAULT onsets in {argv[0]}")
    for onset_s, reason in onsets:
        print(f"onset at {onset_s:.3f} s (stamp): {reason}")
        for topic in CHAIN_TOPICS:
            window = [(log, stamp) for log, stamp, _ in rows.get(topic, [])
                      if onset_s - WINDOW_S <= stamp <= onset_s + 0.1]
            if len(window) < 2:
                continue
            log = np.array([w[0] for w in window])
            stamps = np.array([w[1] for w in window])
            gaps = np.diff(stamps)
            print(f"  {topic:20s} {len(window):4d} samples, largest stamp gap "
                  f"{gaps.max():.3f} s (after {stamps[int(np.argmax(gaps))]:.3f}), largest "
                  f"lag {np.max(log - stamps):.3f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
