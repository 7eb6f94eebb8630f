"""A run's record as a rosbag2 bag (sqlite3 storage), for `ros2 bag info` / `ros2 bag play` on a
ROS machine.

The live record is the model's SQLite file (eg_ros.transition_record): committed per transition,
crash-safe. A bag written by the `rosbags` library commits only when it is closed, so it is the
export at the end of a run, not the live record. Written without ROS: the message definitions come
from msg_defs/."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore, get_types_from_msg

TRANSITION, STATE = "eg_ros_interfaces/msg/Transition", "eg_ros_interfaces/msg/State"
#: Nominal spacing of the messages' timestamps (the record keeps steps, not wall time).
STEP_NANOSECONDS = 1_000_000


def message_directory() -> Path:
    """The .msg files of eg_ros_interfaces: installed (ament index), else the source tree's
    msg_defs/."""
    try:
        from ament_index_python.packages import get_package_share_directory

        installed = Path(get_package_share_directory("eg_ros_interfaces")) / "msg"
        if (installed / "Transition.msg").exists():
            return installed
    except (ImportError, LookupError, ValueError):
        pass
    return Path(__file__).resolve().parents[1] / "msg_defs" / "msg"


def typestore(msg_dir: Path | None = None):
    msg_dir = msg_dir or message_directory()
    store = get_typestore(Stores.ROS2_KILTED)
    types = {}
    for name in ("Transition", "State"):
        types.update(
            get_types_from_msg(
                (msg_dir / f"{name}.msg").read_text(), f"eg_ros_interfaces/msg/{name}"
            )
        )
    store.register(types)
    return store


def write_bag(
    path: Path,
    transitions: np.ndarray,
    cells: list[tuple[int, int]],
    start_state: int,
    try_outs: list[tuple[int, ...]] | None = None,
) -> None:
    """Write (N, 4) [state, action, next_state, reset_to] steps (with the try-outs the model learnt
    at each, if given) as /transition and /state messages: the state at start, then the state after
    every step (the lava reset target when there was one); ``cells`` gives each state's (x, y) on
    the map ((-1, -1) without one)."""
    store = typestore()
    Transition, State = store.types[TRANSITION], store.types[STATE]
    Header, Time = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]
    # Plain ints and one header per step (the transition and the state after it share the
    # stamp): building the messages took as long as serialising and writing them.
    no_try_outs = np.zeros(0, dtype=np.uint32)

    def header(step: int):
        seconds, nanoseconds = divmod(step * STEP_NANOSECONDS, 1_000_000_000)
        return Header(stamp=Time(sec=seconds, nanosec=nanoseconds), frame_id="map")

    def state_message(stamp, step: int, state: int, reset: bool):
        x, y = cells[state]
        return State(header=stamp, step=step, state=state, x=x, y=y, reset=reset)

    with Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3) as writer:
        transition_topic = writer.add_connection("/transition", TRANSITION, typestore=store)
        state_topic = writer.add_connection("/state", STATE, typestore=store)
        writer.write(
            state_topic,
            0,
            store.serialize_cdr(state_message(header(0), 0, start_state, False), STATE),
        )
        for step, (state, action, next_state, reset_to) in enumerate(transitions.tolist()):
            stamp, stamped = (step + 1) * STEP_NANOSECONDS, header(step + 1)
            learnt = (
                np.array(try_outs[step], dtype=np.uint32)
                if try_outs and try_outs[step]
                else no_try_outs
            )
            message = Transition(
                header=stamped,
                step=step,
                state=state,
                action=action,
                next_state=next_state,
                reset_to=reset_to,
                try_outs=learnt,
            )
            writer.write(transition_topic, stamp, store.serialize_cdr(message, TRANSITION))
            after = reset_to if reset_to >= 0 else next_state
            writer.write(
                state_topic,
                stamp,
                store.serialize_cdr(
                    state_message(stamped, step + 1, after, reset_to >= 0), STATE
                ),
            )


def read_bag_transitions(path: Path) -> np.ndarray:
    """(N, 4) [state, action, next_state, reset_to] from a bag written by :func:`write_bag`, in
    step order."""
    from rosbags.rosbag2 import Reader

    store = typestore()
    rows = []
    with Reader(path) as reader:
        connections = [c for c in reader.connections if c.topic == "/transition"]
        for connection, _, raw in reader.messages(connections=connections):
            message = store.deserialize_cdr(raw, connection.msgtype)
            rows.append((
                int(message.step),
                message.state,
                message.action,
                message.next_state,
                message.reset_to,
            ))
    rows.sort()
    if [r[0] for r in rows] != list(range(len(rows))):
        raise ValueError(f"bag {path} does not hold every step exactly once")
    return np.array([r[1:] for r in rows], dtype=np.int64).reshape(-1, 4)
