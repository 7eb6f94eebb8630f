"""empowerment: a mirror of the model's posterior (its snapshot, then the transition stream it
learns from) that serves empowerment gains (eg) by Blahut-Arimoto, and the empowerment landscape
of all states."""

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
from eg_ros.core.shape import WorldShape
from eg_ros.core.models import model_from_counts
from eg_ros.core.explorer import LANDSCAPE_MAX_ITERATIONS, learn
from eg_ros.core.empowerment import model_landscape
from eg_ros.nodes.anticipation import Anticipated, AnticipationCounts
from eg_ros.nodes.parameters import declare_settings
from eg_ros.nodes.answers import RetryLater, answers
from eg_ros.nodes.executor import exit_with, spin
from eg_ros.nodes.gate import SequenceGate
from eg_ros.nodes.maps import learn_world
from eg_ros.nodes.messages import grid_message, probe_from_msg, transition_from_msg
from eg_ros.nodes.samples import (
    SERVER_SETTINGS,
    request_key,
    request_samples,
    request_settings,
)
from eg_ros.nodes.qos import LATCHED_QOS, LATEST_QOS, SERVICE_QOS, STREAM_QOS
from eg_ros.transition_record import Step
from eg_ros_interfaces.msg import ProbeResult, Transition as TransitionMsg
from eg_ros_interfaces.srv import ComputeGains, GetLandscape, GetSnapshot

#: Seconds without an answer from model/snapshot before it is asked again.
SNAPSHOT_RESEND_AFTER = 2.0
#: The mirror's sequence before its first snapshot: below every sequence a request can expect.
NO_SNAPSHOT = -1
#: Seconds the mirror may miss transitions (after a restart) before it resyncs from the model's
#: snapshot: the model repairs its own gaps from the gridworld meanwhile.
GAP_PATIENCE = 0.5
#: Transitions held for the mirror while it waits for a snapshot; the oldest go first beyond this.
MAX_PENDING = 10_000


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
        learn_world(self, self.start)

    def start(self, shape: WorldShape) -> None:
        """Mirror the model's posterior of a world of ``shape``: subscribe, serve, and ask for a
        snapshot."""
        self.shape = shape
        self.model: ForwardModel | None = None
        self.mirrored = SequenceGate(NO_SNAPSHOT)  # every request waits for the first snapshot
        self.warm_starts = WarmStarts()
        self._state_now: int | None = None  # the state the last applied transition left
        self._resyncing = False
        self._pending: dict[int, Step] = {}  # transitions received, not yet applied, by step
        self._gap_since: float | None = None
        self._unfit_step = -1
        self._since_landscape = 0
        self._probe: ProbeResult | None = None  # the newest probe the gridworld drew
        self._last_request: ComputeGains.Request | None = None  # its settings are anticipated
        self.anticipated: Anticipated | None = None
        self.counts = AnticipationCounts()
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
        # The stream the model learns from, not its model_update: the same transitions in the same
        # order, one hop earlier, so that a decision's gains can be computed while the explorer
        # still receives the execute answer.
        self.create_subscription(
            TransitionMsg, "transition", self.on_transition, STREAM_QOS, callback_group=group
        )
        self.create_subscription(
            ProbeResult, "probe_result", self.on_probe, LATEST_QOS, callback_group=group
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

    def destroy_node(self) -> None:
        if getattr(self, "counts", None) is not None:  # started: the map had arrived
            self.get_logger().info(self.counts.summary())
        super().destroy_node()

    def settings_for(self, request: ComputeGains.Request) -> GainSettings:
        """The GainSettings of a gains request (ValueError naming a bad field), reused across
        requests."""
        key = request_key(request)
        if key not in self._settings:
            if len(self._settings) >= 64:
                self._settings.clear()  # a bound for a client that keeps changing its requests
            self._settings[key] = request_settings(
                key, **{name: self.values[name] for name in SERVER_SETTINGS}
            )
            # Before anything the request's horizon, try-outs or batches size is computed.
            self._settings[key].check_work(self.shape.n_actions, 1)
        return self._settings[key]

    # -- mirroring
    # ------------------------------------------------------------------------------------
    def resync(self, why: str) -> None:
        """Ask for the model's whole posterior (sent by housekeeping once the model serves);
        transitions that arrive meanwhile are held and applied after it, from its sequence on."""
        if not self._resyncing:
            self._resyncing, self._snapshot_request = True, None
            self.get_logger().info(f"resynchronising from the model's snapshot ({why})")

    def housekeeping(self) -> None:
        self.mirrored.expire()
        missing = self.missing()
        now = time.monotonic()
        if not missing or self._resyncing:
            self._gap_since = None
        elif self._gap_since is None:
            self._gap_since = now
        elif now - self._gap_since > GAP_PATIENCE:
            self._gap_since = None
            self.resync(missing)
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
            self.shape,
            np.asarray(response.indices, dtype=np.int64),
            np.asarray(response.counts, dtype=float),
            response.alpha,
            response.support,
            self.values["model_storage"],
        )
        self.model = model
        self._state_now = None  # not in a snapshot
        self._resyncing = False
        self.mirrored.set(int(response.sequence))
        self.get_logger().info(f"mirror at sequence {response.sequence} ({model.n_states} states)")
        for step in [step for step in self._pending if step < self.mirrored.value]:
            del self._pending[step]  # in the snapshot
        self._apply_pending()

    def on_transition(self, msg: TransitionMsg) -> None:
        step = transition_from_msg(msg)
        if step.step < self.mirrored.value:
            return  # applied already
        if len(self._pending) >= MAX_PENDING:
            del self._pending[min(self._pending)]  # no snapshot for long: a resync will cover it
        self._pending[step.step] = step
        self._apply_pending()

    def _apply_pending(self) -> None:
        """Apply the held transitions that continue the mirror, in step order."""
        if self.model is None or self._resyncing:
            return
        applied = False
        while (step := self._pending.get(self.mirrored.value)) is not None:
            if not step.fits(self.model.n_states, self.model.n_actions):
                if step.step != self._unfit_step:  # said once; the model refuses it too
                    self._unfit_step = step.step
                    self.get_logger().error(
                        f"transition {step} does not fit this mirror of {self.model.n_states}"
                        " states; it is not applied"
                    )
                break
            del self._pending[step.step]
            learn(self.model, step, step.learnt)
            self._state_now = step.state_after
            self.mirrored.set(self.mirrored.value + 1)
            applied = True
            self._since_landscape += 1
            every = self.values["landscape_every"]
            if every and self._since_landscape >= every:
                self._since_landscape = 0
                try:
                    self.publish_landscape(self.values["landscape_horizon"])
                except ValueError as error:  # its work bound: the mirror goes on
                    self.get_logger().warning(f"landscape not published: {error}", once=True)
        if applied:
            self.anticipate()

    def missing(self) -> str:
        """Why the mirror lacks transitions that exist ('' if it does not): a gap before those
        it holds, or a request expecting more (a transition published before this node's
        subscription matched a restarted gridworld reaches only the model, by its repair)."""
        mirror = self.mirrored.value
        if self._pending and min(self._pending) > mirror:
            return f"gap: the mirror at {mirror}, transitions from step {min(self._pending)} held"
        if self.model is not None and self.mirrored.awaited() > mirror:
            return f"behind: the mirror at {mirror}, a request expects {self.mirrored.awaited()}"
        return ""

    # -- anticipation
    # ---------------------------------------------------------------------------------
    def on_probe(self, msg: ProbeResult) -> None:
        self._probe = msg
        self.anticipate()

    def anticipate(self) -> None:
        """Compute the next decision's gains as soon as the mirror has its transition and the
        gridworld's probe for it has arrived, with the settings of the last request, once per
        request.

        Only oracle requests: their try-outs are the probe, which the gridworld draws only when a
        decision follows (a predictive request's draws need no probe, so nothing says whether a
        request will come for this step)."""
        probe, template = self._probe, self._last_request
        if (
            not self.values["anticipate"]
            or probe is None
            or template is None
            or self.model is None
            or self._resyncing
            or int(probe.step) != self.mirrored.value
            or int(probe.step) <= int(template.step)  # answered already (the probe came late)
            or (self.anticipated is not None and self.anticipated.step == int(probe.step))
        ):
            return
        try:
            settings = self.settings_for(template)
            if settings.gain_mode != "oracle":
                return
            # compute_gains refuses a probe of other candidates or length; one of other draws
            # (the explorer's samples changed) matches no request of these settings.
            samples = probe_from_msg(probe)
            state = int(probe.state)
            self.model.check_state(state)
            warm = self.warm_start(state, settings.horizon)
            result = compute_gains(self.model, state, settings, samples, warm)
        # Never fatal here: the request, if it comes, computes again and answers with the error.
        except Exception:  # noqa: BLE001
            return
        if self.anticipated is not None:
            self.counts.wasted += 1
        # One anticipation per request: a client that stopped asking (the criterion swapped to
        # one the model serves) costs one computation, not one per step.
        self._last_request = None
        self.anticipated = Anticipated(
            step=int(probe.step),
            state=state,
            settings=settings,
            samples=samples,
            warm=warm,
            model=self.model,
            sequence=self.mirrored.value,
            result=result,
            decomposition=result.decomposition(),
        )

    def warm_start(self, state: int, horizon: int):
        """The source to start Blahut-Arimoto from at ``state``, or None (``warm_start`` false),
        as the core's explorer takes it."""
        return self.warm_starts.get(state, horizon) if self.values["warm_start"] else None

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
        warm = self.warm_start(int(request.state), settings.horizon)
        ahead = self.anticipated
        if ahead is not None and ahead.serves(
            int(request.step),
            int(request.state),
            settings,
            samples,
            warm,
            self.model,
            self.mirrored.value,
        ):
            result, parts, self.anticipated = ahead.result, ahead.decomposition, None
            self.counts.taken += 1
        else:
            result = compute_gains(self.model, int(request.state), settings, samples, warm)
            parts = result.decomposition()
            self.counts.computed += 1
        if self.is_decision(request):
            # Only the explorer's decision moves a warm start and is anticipated next: another
            # client's requests (elsewhere, or for other steps) leave the run's course alone.
            self.warm_starts.put(int(request.state), settings.horizon, result)
            self._last_request = request
        response.sequence = self.mirrored.value
        response.gains = np.asarray(to_units(result.gains, units)).tolist()
        response.gaps = np.asarray(to_units(result.candidate_gaps, units)).tolist()
        response.empowerment = float(to_units(result.empowerment, units))
        response.empowerment_gap = float(to_units(result.empowerment_gap, units))
        response.iterations, response.certified = result.iterations, result.certified
        if parts is not None:
            response.novelty = np.asarray(to_units(parts.novelty, units)).tolist()
            response.progress = np.asarray(to_units(parts.progress, units)).tolist()
        return response

    def is_decision(self, request: ComputeGains.Request) -> bool:
        """Whether ``request`` is the decision of the world's current step: for the step the
        mirror is at, from the state the last step left."""
        return int(request.step) == self.mirrored.value and self._state_now in (
            None,
            int(request.state),
        )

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
        self.show_landscape(result.capacity)

    def show_landscape(self, capacity: np.ndarray) -> None:
        """Publish E^T of every state on the map (each cell its best state's), where the world
        has a map."""
        if self.shape.grid is not None:
            cells = self.shape.cell_values(capacity, np.maximum)
            now = self.get_clock().now().to_msg()
            self.landscape_pub.publish(grid_message(self.shape.grid, cells, now))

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
        self.show_landscape(result.capacity)
        return response


def main(args: list[str] | None = None) -> int:
    return spin(EmpowermentNode, args)


def console_script() -> None:
    """``ros2 run eg_ros empowerment``: main(), then the quick exit of exit_with."""
    exit_with(main)


if __name__ == "__main__":
    console_script()
