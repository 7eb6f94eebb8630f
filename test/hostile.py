"""A hostile client of a running graph: random invalid or read-only requests to every service and
invalid values to every node's parameters, one after another as fast as they are answered, with a
tally per surface. It never sends what would change the run (a valid execute, a valid value of a
live parameter): the run must decide as if it were not there. Used by test_hostile.py and
bench/benchmark_hostile.py."""

from __future__ import annotations

import time
from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.node import Node

from eg_ros.run.graph_client import RESEND_AFTER, SERVICE_TYPES
from eg_ros.nodes.calls import call_until_answered
from eg_ros.nodes.qos import SERVICE_QOS
from eg_ros.settings import NODE_SETTINGS, SETTINGS
from eg_ros_interfaces.msg import ProbeResult
from eg_ros_interfaces.srv import (
    ComputeGains,
    Execute,
    GetLandscape,
    GetSnapshot,
    GetTransitions,
    Probe,
)

UINT32, UINT64 = 2**32 - 1, 2**64 - 1
SURFACES = (
    "empowerment/compute_gains",
    "model/compute_gains",
    "execute",
    "probe",
    "gridworld/transitions",
    "model/snapshot",
    "empowerment/landscape",
    "parameters",
)
#: Each service surface's type, as the graph's clients know it.
TYPES = {name: SERVICE_TYPES[name] for name in SURFACES if name != "parameters"}


@dataclass
class Tally:
    """What one surface answered: requests tried, refused (with a reason), answered (a read-only
    request served, OK), unanswered within the timeout, resent (an answer lost, as any client's
    may be: one resend), and the answers' latencies (s)."""

    tried: int = 0
    resent: int = 0
    refused: int = 0
    answered: int = 0
    unanswered: int = 0
    seconds: list[float] = field(default_factory=list)


class HostileClient(Node):
    def __init__(self, seed: int = 0, timeout: float = 30.0, **node_options) -> None:
        super().__init__("hostile_client", **node_options)
        self.rng = np.random.default_rng(seed)
        self.timeout = timeout
        self.tallies: dict[str, Tally] = defaultdict(Tally)
        self.surface_clients = {
            name: self.create_client(kind, name, qos_profile=SERVICE_QOS)
            for name, kind in TYPES.items()
        }
        self.parameter_clients = {
            node: self.create_client(SetParameters, f"{node}/set_parameters")
            for node in NODE_SETTINGS
        }

    # -- the requests
    def wide(self, top: int, usual: int = 12) -> int:
        """Mostly small values, where the work is, and the type's whole range."""
        pick = self.rng.random()
        if pick < 0.6:
            return int(self.rng.integers(0, usual + 1))
        return top if pick < 0.7 else int(self.rng.integers(0, top, dtype=np.uint64))

    def text(self) -> str:
        return str(self.rng.choice(
            ["", "eg", "ig", "pe", "novelty", "random", "action", "sequence", "oracle",
             "predictive", "Eg", "x" * 50]
        ))

    def request(self, surface: str):
        wide, text = self.wide, self.text
        if surface.endswith("compute_gains"):
            probe = ProbeResult(
                step=wide(UINT64), state=wide(UINT32, 80), candidates=wide(UINT32, 6),
                samples=wide(UINT32, 10), length=wide(UINT32, 3),
                next_states=[wide(UINT32, 80) for _ in range(int(self.rng.integers(0, 60)))],
            )
            return ComputeGains.Request(
                criterion=text(), state=wide(UINT32, 80), horizon=wide(UINT32, 3),
                objective=text(), gain_mode=text(), samples=wide(UINT32, 10),
                batches=wide(UINT32, 3), seed=wide(UINT64), step=wide(UINT64, 50),
                expected_sequence=wide(UINT64, 0), probe=probe,
            )
        if surface == "execute":
            # Never one the world would execute: an action no world has, or a step far ahead.
            if self.rng.random() < 0.5:
                return Execute.Request(step=wide(UINT64), action=int(self.rng.integers(64, 256)))
            return Execute.Request(
                step=int(self.rng.integers(2**60, 2**63)), action=wide(255, 6),
                probe_samples=wide(UINT32), probe_horizon=wide(UINT32, 3),
                try_outs=wide(UINT32),
            )
        if surface == "probe":
            return Probe.Request(
                step=wide(UINT64, 10**9), samples=wide(UINT32), horizon=wide(UINT32, 3)
            )
        if surface == "gridworld/transitions":
            return GetTransitions.Request(first_step=wide(UINT64, 5000), count=wide(UINT32, 50))
        if surface == "empowerment/landscape":
            return GetLandscape.Request(horizon=wide(UINT32, 3))
        return GetSnapshot.Request()

    def bad_parameter(self) -> tuple[str, ParameterMsg]:
        """A value its node refuses: read-only, of the wrong type, or outside its rule."""
        node = str(self.rng.choice(sorted(NODE_SETTINGS)))
        name = str(self.rng.choice(NODE_SETTINGS[node]))
        setting = SETTINGS[name]
        value = ParameterValue()
        if not setting.live or setting.type is bool:  # read-only, or a string for a bool
            value.type, value.string_value = ParameterType.PARAMETER_STRING, "hostile"
        elif setting.choices:
            value.type, value.string_value = ParameterType.PARAMETER_STRING, "no such choice"
        elif setting.type is int:  # every live whole-number setting has a lower bound
            outside = [int(setting.low) - 1]
            if setting.high is not None:
                outside.append(int(setting.high) + 1)
            value.type = ParameterType.PARAMETER_INTEGER
            value.integer_value = int(self.rng.choice(outside))
        else:
            value.type = ParameterType.PARAMETER_DOUBLE
            value.double_value = float(self.rng.choice([np.nan, np.inf, -1.0, -1e300]))
        return node, ParameterMsg(name=name, value=value)

    # -- the attack
    def send(self, client, request, spin, tally: Tally):
        """The answer (None: none within the timeout), resent after RESEND_AFTER s (doubling), as
        the explorer resends: every request here is idempotent."""
        response, sends = call_until_answered(
            client, request, spin, RESEND_AFTER, time.monotonic() + self.timeout
        )
        tally.resent += int(sends > 1)
        return response

    def attack_once(self, spin) -> None:
        """One request to one surface, chosen at random; its answer tallied."""
        surface = str(self.rng.choice(SURFACES))
        tally = self.tallies[surface]
        tally.tried += 1
        started = time.monotonic()
        if surface == "parameters":
            node, parameter = self.bad_parameter()
            response = self.send(
                self.parameter_clients[node],
                SetParameters.Request(parameters=[parameter]),
                spin,
                tally,
            )
            ok = response is not None and response.results[0].successful
            if ok:
                raise AssertionError(f"{node} accepted {parameter}: a hostile value")
            refused = response is not None
        else:
            client = self.surface_clients[surface]
            if not client.service_is_ready():
                tally.tried -= 1
                return
            response = self.send(client, self.request(surface), spin, tally)
            ok = response is not None and getattr(response, "success", True)
            refused = response is not None and not ok
            if refused and response.message.startswith("internal error"):
                raise AssertionError(f"{surface} failed on a hostile request: {response.message}")
        if response is None:
            tally.unanswered += 1
            return
        tally.seconds.append(time.monotonic() - started)
        tally.refused += int(refused)
        tally.answered += int(not refused)

    def rows(self) -> list[dict]:
        """Per surface: tried, refused, answered, unanswered, latency p50 / p99 / max (ms)."""
        rows = []
        for surface in SURFACES:
            tally = self.tallies[surface]
            seconds = np.asarray(tally.seconds or [np.nan]) * 1e3
            rows.append({
                "surface": surface,
                "tried": tally.tried,
                "refused": tally.refused,
                "answered": tally.answered,
                "unanswered": tally.unanswered,
                "resent": tally.resent,
                "p50_ms": float(np.nanpercentile(seconds, 50)),
                "p99_ms": float(np.nanpercentile(seconds, 99)),
                "max_ms": float(np.nanmax(seconds)),
            })
        return rows
