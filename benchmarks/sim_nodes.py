"""Experiments spread over several simulation nodes (`its launch --sim-nodes N`): the frame
rate of the full system (simulation nodes, analysis, recorder; headless, --fast) with 1, 2 and
4 simulation nodes for 4 and 16 experiments of the 41 x 41 benchmark sheet at dt = 1/60 s, on
this machine's cores (every process on both, as a user runs them); and one node stepping half
of them, which is what each of two hosts would step. Writes docs/benchmarks/sim_nodes.md and
the README's block.
"""

from __future__ import annotations

import sys

import end_to_end
from its_sim_node.validation import figures as readme
from common import OUT, machine, progress

N = 41
TIME_STEP = 1 / 60
NODES = (1, 2, 4)
EXPERIMENTS = {4: 2.0, 16: 1.0}  # experiments: simulated seconds run (120 and 60 frames)
REPEATS = 2  # runs of each configuration, the fastest kept (the least disturbed)


def main() -> int:
    OUT.mkdir(parents=True, exist_ok=True)
    lines = [
        "# Experiments over several simulation nodes",
        "",
        f"Machine: {machine()}; every process on both cores.",
        "",
        f"`its launch --headless --fast --record --sim-nodes N`, the {N} x {N} benchmark sheet "
        "(docs/benchmarks/README.md) as E experiments side by side, dt = 1/60 s, the "
        "simulation nodes, the analysis node and the recorder; frames per second of the "
        "recording (every experiment of a frame is published before the next frame is "
        "stepped: the nodes run in lock step), start-up and the first "
        f"{end_to_end.WARM_UP} frames excluded, the fastest of {REPEATS} runs. 60 frames per "
        "second is real time.",
        "",
        "| experiments | 1 node [frames/s] | 2 nodes | 4 nodes | 1 node, half of them |",
        "|---|---|---|---|---|",
    ]
    rates = {}
    for experiments, duration in EXPERIMENTS.items():
        row = []
        for nodes in (*NODES, "half"):
            count, sim_nodes = (experiments // 2, 1) if nodes == "half" else (experiments, nodes)
            progress(f"bench: {count} experiments of {N} x {N} on {sim_nodes} simulation node(s)")
            rate = max(
                end_to_end.launch_rate(
                    N,
                    duration=duration,
                    time_step=TIME_STEP,
                    experiments=count,
                    sim_nodes=sim_nodes,
                )["rate"]
                for _ in range(REPEATS)
            )
            rates[experiments, nodes] = rate
            row.append(f"{rate:.1f}")
        lines.append(f"| {experiments} | " + " | ".join(row) + " |")
    ratios = "; ".join(
        f"{e} experiments: 2 nodes {rates[e, 2] / rates[e, 1]:.2f}x the rate of one, "
        f"4 nodes {rates[e, 4] / rates[e, 1]:.2f}x"
        for e in EXPERIMENTS
    )
    lines += [
        "",
        f"On this one 2-core machine ({ratios}) the nodes share the same two cores: one node "
        "already steps its experiments on both (a thread per core), so more nodes add "
        "processes, not cores. What they change is the parts' wire (each part's states cross "
        "the loopback to the analysis node and the recorder, as part 0's do), the lock step's "
        "round trip per frame, and that each process publishes and serializes its own share "
        "beside the others instead of after them. A second host adds its cores: each node then "
        "steps half of the experiments, and the last column, one node stepping half of them "
        "with its analysis node and recorder beside it, is the most each host's share can run "
        "at; two hosts reach it only while the analysis node and the recorder, which still "
        "read every experiment, keep up (on a third host, or with cores to spare).",
        "",
    ]
    for experiments in EXPERIMENTS:
        one, two, four, half = (rates[experiments, k] for k in (*NODES, "half"))
        readme.headline(
            "sim nodes",
            f"- {experiments} experiments of the {N} x {N} sheet, dt = 1/60 s, full system on "
            f"this 2-core machine: {one:.1f} frames/s on 1 simulation node, {two:.1f} on 2, "
            f"{four:.1f} on 4; one node stepping half of them (the most a second host's share "
            f"runs at) {half:.1f}",
        )
    text = "\n".join(lines)
    (OUT / "sim_nodes.md").write_text(text)
    readme.publish("sim-nodes", ["sim nodes"])
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
