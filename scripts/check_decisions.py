#!/usr/bin/env python3
"""Does today's science core decide as the core a report was made on? A report's provenance check.

A report made on an older core stands for today's only if today's core takes the same actions on
the report's runs. For each case of the report (a built-in world and explorer settings of its
study), each seed runs ``--steps`` steps in a fresh process of ``--checkout`` (a checkout of the
report's core) and then in one of this checkout, with the older run's effective settings, defaults
included: a default that changed since must not pass for a change of the core. Writes
reports/<report>/CORE_CHECK.md: per case and seed, the same actions or the first step that differs.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import bootstrap  # noqa: E402

#: A report's cases: (world preset, explorer settings), explorers of its own study.
CASES = {
    "noise": [
        ("action_noise_small", {"criterion": "eg", "horizon": 1, "batches": 1}),
        ("action_noise_small", {"criterion": "eg", "horizon": 1, "batches": 8}),
        ("action_noise_large", {"criterion": "eg", "horizon": 3, "batches": 4}),
        ("state_noise_room", {"criterion": "eg", "horizon": 2, "objective": "sequence"}),
        ("state_noise_room", {"criterion": "eg", "horizon": 2, "objective": "sequence",
                              "sequence_execution": "first"}),
        ("state_noise_room", {"criterion": "ig"}),
        ("state_noise_room", {"criterion": "random"}),
    ],
    "fidelity": [
        ("open_room", {"criterion": "eg", "horizon": 3, "support": s, "update": u})
        for s in ("neighbours", "all") for u in ("transition", "try_outs")
    ] + [
        ("lava_room", {"criterion": "eg", "horizon": 3}),
        ("four_rooms", {"criterion": "ig"}),
        ("action_noise_medium", {"criterion": "pe"}),
    ],
}

#: Run in a fresh interpreter with a checkout first on the path: one run, JSON out. Settings the
#: checkout's ExplorerConfig lacks are returned, not passed.
RUN = """
import dataclasses, json, sys
import eg_ros.core
from eg_ros.core import Explorer, ExplorerConfig
from eg_ros.core.world import GridWorld
world_name, seed, steps = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
settings = json.loads(sys.argv[4])
fields = ExplorerConfig.__dataclass_fields__
known = {k: v for k, v in settings.items() if k in fields and k != "seed"}
config = ExplorerConfig(seed=seed, **known)
explorer = Explorer(GridWorld.from_preset(world_name, seed=seed), config)
for _ in range(steps):
    explorer.step()
plain = (int, float, str)
effective = {k: v for k, v in dataclasses.asdict(config).items() if isinstance(v, plain)}
actions = [int(a) for a in explorer.result.actions]
print(json.dumps(dict(core=eg_ros.core.__file__, actions=actions, config=effective,
                      unknown=sorted(set(settings) - set(fields)))))
"""


def run(checkout: Path, world: str, seed: int, steps: int, settings: dict) -> dict:
    """One run in a fresh process of ``checkout``: its actions, effective config, unknown keys."""
    done = subprocess.run(
        [sys.executable, "-c", RUN, world, str(seed), str(steps), json.dumps(settings)],
        cwd=checkout, env={**os.environ, "PYTHONPATH": str(checkout)},
        capture_output=True, text=True, check=False,
    )
    if done.returncode != 0:
        raise SystemExit(f"{checkout}: {world} {settings} seed {seed} failed:\n{done.stderr}")
    answer = json.loads(done.stdout.splitlines()[-1])
    if not Path(answer["core"]).resolve().is_relative_to(checkout):
        raise SystemExit(f"{checkout}: the run imported the core from {answer['core']}")
    return answer


def first_difference(a: list[int], b: list[int]) -> int | None:
    """The first step (0-based) where two action lists differ, None if they are equal."""
    for step, (x, y) in enumerate(zip(a, b)):
        if x != y:
            return step
    return None if len(a) == len(b) else min(len(a), len(b))


def main() -> int:
    from eg_ros.reproduction.runner import core_version, core_version_at

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--report", choices=sorted(CASES), required=True)
    parser.add_argument("--checkout", type=Path, required=True,
                        help="a checkout of the commit whose core the report was made on")
    parser.add_argument("--steps", type=int, default=2000, help="steps per run (the studies')")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--out", type=Path, help="default reports/<report>/CORE_CHECK.md")
    arguments = parser.parse_args()
    old = arguments.checkout.resolve()
    old_version = core_version_at(old / "eg_ros" / "core")
    rows, same_runs, runs = [], 0, 0
    for world, settings in CASES[arguments.report]:
        for seed in arguments.seeds:
            before = run(old, world, seed, arguments.steps, settings)
            now = run(ROOT, world, seed, arguments.steps, before["config"])
            differs = first_difference(before["actions"], now["actions"])
            runs += 1
            same_runs += differs is None
            verdict = "same actions" if differs is None else f"differ from step {differs}"
            if before["unknown"]:
                verdict += f" (the older core lacks {', '.join(before['unknown'])})"
            label = " ".join(f"{k}={v}" for k, v in settings.items())
            rows.append(f"| {world} | {label} | {seed} | {verdict} |")
            print(rows[-1], flush=True)
    out = arguments.out or ROOT / "reports" / arguments.report / "CORE_CHECK.md"
    out.write_text("\n".join([
        "# Does today's core decide as this report's did?",
        "",
        (f"This report was made on core {old_version}; today's is {core_version()}. Each run"
         f" below took {arguments.steps} steps in both, today's with the older run's effective"
         f" settings (defaults included): {same_runs} of {runs} runs take the same actions."
         " Where they differ, the report's numbers are the older core's, not today's. Made by"
         f" `python3 scripts/check_decisions.py --report {arguments.report} --checkout"
         " <checkout of that core's commit>`."),
        "",
        "| world | explorer | seed | today's core against the report's |",
        "| --- | --- | --- | --- |",
        *rows,
        "",
    ]))
    print(f"{same_runs} of {runs} runs take the same actions; written {out}")
    return 0


if __name__ == "__main__":
    bootstrap.reexec_in_environment(__file__, sys.argv[1:])
    sys.path.insert(0, str(ROOT))
    raise SystemExit(main())
