#!/usr/bin/env python3
"""Per-step latency of the core: EG (the defaults) in the 9 x 9 room and on a 100 x 100 room.

A user watching a run feels the slowest step, not the mean. For each configuration (room, T) this
prints steps per second, the median, 99th percentile and largest step time, and the decisions the
bounds left unsettled, over ``--steps`` steps after a warm-up. With ``--checkout DIR`` (repeatable)
each configuration also runs in the checkout DIR of another commit, in turn with this one, each in
a fresh process: the machine is noisy, so compare the rows of one invocation."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import bootstrap  # noqa: E402

if __name__ == "__main__":
    bootstrap.reexec_in_environment(__file__, sys.argv[1:])

#: (room side, horizon, timed steps, warm-up steps) of the default set.
CONFIGURATIONS = [(9, 1, 5000, 100), (9, 3, 5000, 100), (9, 5, 300, 20), (100, 1, 3000, 100),
                  (100, 3, 3000, 100), (100, 5, 300, 20)]

#: Run in a fresh interpreter with the checkout first on the path: one configuration, JSON out.
MEASURE = """
import json, sys, time
import numpy as np
side, horizon, steps, warm_up, seed = map(int, sys.argv[1:6])
settings = json.loads(sys.argv[6])
from eg_ros.core import Explorer, ExplorerConfig
from eg_ros.core.world import GridWorld
if side == 9:  # the preset, which older commits have too
    world = GridWorld.from_preset("open_room", seed=seed)
else:
    from eg_ros.core.gridmap import open_room_text, parse_map
    world = GridWorld(parse_map(open_room_text(side), f"open {side} x {side}"), seed=seed)
# A setting an older commit does not have is its fixed behaviour (before `update`, every step
# learnt its transition).
known = {k: v for k, v in settings.items() if k in ExplorerConfig.__dataclass_fields__}
explorer = Explorer(world, ExplorerConfig(horizon=horizon, seed=seed, **known))
for _ in range(warm_up):
    explorer.step()
times, unsettled = [], 0
for _ in range(steps):
    started = time.perf_counter()
    explorer.step()
    times.append(time.perf_counter() - started)
    unsettled += int(not getattr(explorer.last_gains, "certified", True))
times = np.array(times) * 1e3
print(json.dumps(dict(rate=steps / times.sum() * 1e3, p50=float(np.median(times)),
                      p99=float(np.percentile(times, 99)), max=float(times.max()),
                      unsettled=unsettled, actions=explorer.result.actions)))
"""


def measure(checkout: Path, configuration: tuple, seed: int, settings: dict) -> dict:
    """One (side, horizon, steps, warm-up) configuration in a fresh process of ``checkout``, with
    explorer ``settings``; its figures (ms, steps/s)."""
    completed = subprocess.run(
        [sys.executable, "-c", MEASURE, *map(str, (*configuration, seed)), json.dumps(settings)],
        cwd=checkout,
        env={**os.environ, "PYTHONPATH": str(checkout)},
        capture_output=True,
        text=True,
        check=False,
    )
    if completed.returncode:
        raise SystemExit(f"{checkout}: {configuration} failed:\n{completed.stderr}")
    return json.loads(completed.stdout.splitlines()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--checkout", type=Path, action="append", default=[],
                        help="another commit's checkout to time in turn with this one")
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--only", nargs="*", default=None, metavar="SIDExT",
                        help="configurations to run, e.g. 9x3 100x5 (default: all)")
    parser.add_argument("--steps", type=int, default=None, help="timed steps of every row")
    parser.add_argument("--set", nargs="*", default=[], metavar="NAME=VALUE",
                        help="explorer settings, e.g. update=transition support=all")
    args = parser.parse_args()
    checkouts = [ROOT, *(path.resolve() for path in args.checkout)]
    settings = dict(item.split("=", 1) for item in args.set)
    print(f"{'checkout':28s} room       T  steps/s   p50 ms   p99 ms   max ms  unsettled")
    for side, horizon, steps, warm_up in CONFIGURATIONS:
        if args.only is not None and f"{side}x{horizon}" not in args.only:
            continue
        steps = args.steps or steps
        rows = {}
        for checkout in checkouts:
            started = time.perf_counter()
            rows[checkout] = figures = measure(
                checkout, (side, horizon, steps, warm_up), args.seed, settings
            )
            print(
                f"{str(checkout)[-28:]:28s} {side:3d} x {side:<3d} {horizon:2d} "
                f"{figures['rate']:8.1f} {figures['p50']:8.2f} {figures['p99']:8.2f} "
                f"{figures['max']:8.1f}  {figures['unsettled']:5d} of {steps}"
                f"  ({time.perf_counter() - started:.0f} s)",
                flush=True,
            )
        if len(checkouts) > 1:
            same = all(rows[c]["actions"] == rows[ROOT]["actions"] for c in checkouts)
            print(f"{'':28s} the same actions in every checkout: {same}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
