"""empowerment: a mirror of the model's posterior (snapshot, then the update stream) that serves
empowerment gains (eg) by Blahut-Arimoto, and the empowerment landscape of all states."""

from __future__ import annotations

import time

import numpy as np
from nav_msgs.msg import OccupancyGrid
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.task import Future

from eg_ros.core.blahut_arimoto import to_units
from eg_ros.core.criteria import (
    GainSettings,
    WarmStarts,
    check_served,
    compile_kernels,
    compute_gains,
)
from eg_ros.core.forward_model import ForwardModel
from eg_ros.core.models import model_from_counts
from eg_ros.core.explorer import LANDSCAPE_MAX_ITERATIONS, learn
from eg_ros.core.empowerment import model_landscape
from eg_ros.nodes.parameters import declare_settings
from eg_ros.settings import default
from eg_ros.nodes.answers import RetryLater, answers
from eg_ros.nodes.executor import exit_with, spin
from eg_ros.nodes.gate import SequenceGate
from eg_ros.nodes.maps import learn_grid
from eg_ros.nodes.messages import grid_message, transition_from_msg
from eg_ros.nodes.samples import request_samples
from eg_ros.nodes.qos import LATCHED_QOS, SERVICE_QOS, STREAM_QOS
from eg_ros_interfaces.msg import ModelUpdate
from eg_ros_interfaces.srv import ComputeGains, GetLandscape, GetSnapshot

#: Seconds without an answer from model/snapshot before it is asked again.
SNAPSHOT_RESEND_AFTER = 2.0
#: The mirror's sequence before its first snapshot: below every sequence a request can expect.
NO_SNAPSHOT = -1


class EmpowermentNode(Node):
    def __init__(self, **node_options) -> None:
        super().__init__("empowerment", **node_options)
        # Settings built from the parameters, per request kind: rebuilt after every accepted
        # change, not per request (a validated GainSettings would cost each gains request more
        # than its bookkeeping).
        self._settings: dict[tuple, GainSettings] = {}
        self.values = declare_settings(
            self, "empowerment", on_change=lambda _: self._settings.clear()
        )
        # Before serving: the first gains request would otherwise compile numba's kernels (tens of
        # seconds without numba's cache, which set-up fills; well under one to load it).
        started = time.monotonic()
        compile_kernels()
        if time.monotonic() - started > 2.0:
            self.get_logger().info(
                f"compiled the numba kernels in {time.monotonic() - started:.1f} s"
            )
        learn_grid(self, self.start)

    def start(self, grid) -> None:
        """Mirror the model's posterior on ``grid``: subscribe, serve, and ask for a snapshot."""
        self.grid = grid
        self.model: ForwardModel | None = None
        self.mirrored = SequenceGate(NO_SNAPSHOT)  # every request waits for the first snapshot
        self.warm_starts = WarmStarts()
        self._resyncing = False
        self._since_landscape = 0
        self.landscape_pub = self.create_publisher(
            OccupancyGrid, "empowerment_landscape", LATCHED_QOS
        )
        # Reentrant: a gains request awaiting the update stream must not hold the node's (mutually
        # exclusive) default group, or the subscription that would wake it could never run. One
        # thread runs them all.
        group = ReentrantCallbackGroup()
        self.snapshot_client = self.create_client(
            GetSnapshot, "model/snapshot", qos_profile=SERVICE_QOS, callback_group=group
        )
        self.create_subscription(
            ModelUpdate, "model_update", self.on_update, STREAM_QOS, callback_group=group
        )
        self.create_service(
            ComputeGains,
            "~/compute_gains",
            self.compute_gains,
            qos_profile=SERVICE_QOS,
            callback_group=group,
        )
        self.create_service(
            GetLandscape,
            "~/landscape",
            self.landscape,
            qos_profile=SERVICE_QOS,
            callback_group=group,
        )
        self._snapshot_request: Future | None = None
        self._snapshot_sent = 0.0
        self.create_timer(0.1, self.housekeeping, callback_group=group)
        self.resync("start")

    def settings_for(self, request: ComputeGains.Request) -> GainSettings:
        """The GainSettings of a gains request (ValueError naming a bad field), reused across
        requests."""
        key = (
            int(request.horizon),
            request.objective or default("objective"),
            max(1, request.samples),
            request.gain_mode or default("gain_mode"),
            max(1, request.batches),
        )
        if key not in self._settings:
            if len(self._settings) >= 64:
                self._settings.clear()  # a bound for a client that keeps changing its requests
            horizon, objective, samples, gain_mode, batches = key
            get = self.values.get
            self._settings[key] = GainSettings(
                criterion="eg",
                horizon=horizon,
                objective=objective,
                samples=samples,
                gain_mode=gain_mode,
                tolerance=get("tolerance"),
                max_iterations=get("max_iterations"),
                stopping=get("stopping"),
                tie_tolerance=get("tie_tolerance"),
                batches=batches,
            )
        return self._settings[key]

    # -- mirroring
    # ------------------------------------------------------------------------------------
    def resync(self, why: str) -> None:
        """Ask for the model's whole posterior (sent by housekeeping once the model serves);
        updates that arrive meanwhile are covered by the snapshot or re-applied after it."""
        if not self._resyncing:
            self._resyncing, self._snapshot_request = True, None
            self.get_logger().info(f"resynchronising from the model's snapshot ({why})")

    def housekeeping(self) -> None:
        self.mirrored.expire()
        if not self._resyncing or not self.snapshot_client.service_is_ready():
            return
        if (
            self._snapshot_request is not None
            and time.monotonic() - self._snapshot_sent > SNAPSHOT_RESEND_AFTER
        ):
            # A lost answer must not leave the mirror waiting for ever: ask again.
            self.snapshot_client.remove_pending_request(self._snapshot_request)
            self._snapshot_request = None
        if self._snapshot_request is None:
            self._snapshot_sent = time.monotonic()
            self._snapshot_request = self.snapshot_client.call_async(GetSnapshot.Request())
            self._snapshot_request.add_done_callback(self._on_snapshot)

    def _on_snapshot(self, future) -> None:
        self._snapshot_request = None
        response = future.result()
        if response is None:
            return  # asked again at the next housekeeping
        model = model_from_counts(
            self.grid,
            np.asarray(response.indices, dtype=np.int64),
            np.asarray(response.counts, dtype=float),
            response.alpha,
            response.support,
            self.values["model_storage"],
        )
        self.model = model
        self._resyncing = False
        self.mirrored.set(int(response.sequence))
        self.get_logger().info(f"mirror at sequence {response.sequence} ({model.n_states} states)")

    def on_update(self, msg: ModelUpdate) -> None:
        if self.model is None or self._resyncing:
            return  # the coming snapshot includes it or later ones
        sequence = int(msg.sequence)
        if sequence <= self.mirrored.value:
            return
        if sequence != self.mirrored.value + 1:
            self.get_logger().error(
                f"gap in the model updates: mirror at {self.mirrored.value}, received {sequence}"
            )
            self.resync("gap")
            return
        step = transition_from_msg(msg.transition)
        learn(self.model, step, step.learnt)
        self.mirrored.set(sequence)
        self._since_landscape += 1
        every = self.values["landscape_every"]
        if every and self._since_landscape >= every:
            self._since_landscape = 0
            self.publish_landscape(self.values["landscape_horizon"])

    # -- services
    # -------------------------------------------------------------------------------------
    async def _wait_for(self, expected: int) -> None:
        timeout = self.values["wait_timeout"]
        if not await self.mirrored.reached(expected, timeout):
            if self.model is None:
                raise RetryLater(
                    f"no snapshot of the model after {timeout} s (is model/snapshot served?)"
                )
            raise RetryLater(
                f"the mirror has {self.mirrored.value} transitions, the request expects"
                f" {expected}; still waiting after {timeout} s"
            )

    @answers("compute_gains")
    async def compute_gains(
        self, request: ComputeGains.Request, response: ComputeGains.Response
    ) -> ComputeGains.Response:
        units = self.values["units"]
        response.units = units
        check_served(request.criterion, "empowerment")
        settings = self.settings_for(request)
        await self._wait_for(int(request.expected_sequence))
        self.model.check_state(request.state)
        samples = request_samples(self.model, request, settings)
        warm = self.warm_starts.get(int(request.state), settings.horizon)
        result = compute_gains(self.model, int(request.state), settings, samples, warm)
        self.warm_starts.put(int(request.state), settings.horizon, result)
        response.sequence = self.mirrored.value
        response.gains = np.asarray(to_units(result.gains, units)).tolist()
        response.gaps = np.asarray(to_units(result.candidate_gaps, units)).tolist()
        response.empowerment = float(to_units(result.empowerment, units))
        response.empowerment_gap = float(to_units(result.empowerment_gap, units))
        response.iterations, response.certified = result.iterations, result.certified
        parts = result.decomposition()
        if parts is not None:
            response.novelty = np.asarray(to_units(parts.novelty, units)).tolist()
            response.progress = np.asarray(to_units(parts.progress, units)).tolist()
        return response

    def _landscape(self, horizon: int):
        if self.model is None:
            raise ValueError("no posterior mirrored yet; the model node is not reachable")
        sequence = self.mirrored.value
        get = self.values.get
        result = model_landscape(
            self.model,
            horizon,
            get("tolerance"),
            min(get("max_iterations"), LANDSCAPE_MAX_ITERATIONS),
            stopping=get("stopping"),
        )
        return result, sequence

    def publish_landscape(self, horizon: int) -> None:
        result, _ = self._landscape(horizon)
        self.landscape_pub.publish(
            grid_message(self.grid, result.capacity, self.get_clock().now().to_msg())
        )

    @answers("landscape")
    def landscape(
        self, request: GetLandscape.Request, response: GetLandscape.Response
    ) -> GetLandscape.Response:
        units = self.values["units"]
        response.units = units
        horizon = int(request.horizon) or self.values["landscape_horizon"]
        result, response.sequence = self._landscape(horizon)
        response.empowerment = np.asarray(to_units(result.capacity, units)).tolist()
        response.gaps = np.asarray(to_units(result.gap, units)).tolist()
        self.landscape_pub.publish(
            grid_message(self.grid, result.capacity, self.get_clock().now().to_msg())
        )
        return response


def main(args: list[str] | None = None) -> int:
    return spin(EmpowermentNode, args)


def console_script() -> None:
    """``ros2 run eg_ros empowerment``: main(), then the quick exit of exit_with."""
    exit_with(main)


if __name__ == "__main__":
    console_script()
