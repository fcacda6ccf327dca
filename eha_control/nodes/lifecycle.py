# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
A managed node whose lifecycle services are built on rclpy's public API.

rclpy's own ChangeState service raises RCLError out of the executor for a
transition the current state does not have (``ros2 lifecycle set`` checks
client-side; ``ros2 service call``, launch events and lifecycle managers do
not), which ends the thread that serves every service of the node.  So the
node is a ``LifecycleNode`` without rcl's communication interface; this class
serves the same five services and the ``~/transition_event`` topic itself,
refuses an invalid request with ``success: false`` and a WARN, and runs a
valid one through the public ``trigger_*`` methods, that is, through the
node's ``on_configure`` ... ``on_error`` callbacks.  The state table is rcl's
default state machine (test_lifecycle checks it against rcl's own).
"""

import threading
import traceback
from typing import Dict, Optional, Tuple

from lifecycle_msgs.msg import State, Transition, TransitionDescription, TransitionEvent
from lifecycle_msgs.srv import ChangeState, GetAvailableStates, GetAvailableTransitions, GetState
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

UNCONFIGURED, INACTIVE, ACTIVE, FINALIZED = (
    State.PRIMARY_STATE_UNCONFIGURED, State.PRIMARY_STATE_INACTIVE,
    State.PRIMARY_STATE_ACTIVE, State.PRIMARY_STATE_FINALIZED)
ERRORPROCESSING = State.TRANSITION_STATE_ERRORPROCESSING
LABELS = {UNCONFIGURED: 'unconfigured', INACTIVE: 'inactive', ACTIVE: 'active',
          FINALIZED: 'finalized', State.TRANSITION_STATE_CONFIGURING: 'configuring',
          State.TRANSITION_STATE_CLEANINGUP: 'cleaningup',
          State.TRANSITION_STATE_SHUTTINGDOWN: 'shuttingdown',
          State.TRANSITION_STATE_ACTIVATING: 'activating',
          State.TRANSITION_STATE_DEACTIVATING: 'deactivating',
          ERRORPROCESSING: 'errorprocessing'}

CONFIGURE, CLEANUP, ACTIVATE, DEACTIVATE = (
    Transition.TRANSITION_CONFIGURE, Transition.TRANSITION_CLEANUP,
    Transition.TRANSITION_ACTIVATE, Transition.TRANSITION_DEACTIVATE)
SHUTDOWN = {UNCONFIGURED: Transition.TRANSITION_UNCONFIGURED_SHUTDOWN,
            INACTIVE: Transition.TRANSITION_INACTIVE_SHUTDOWN,
            ACTIVE: Transition.TRANSITION_ACTIVE_SHUTDOWN}

# transition id -> (label, start, transition state, goal, goal on FAILURE, first id of results)
TRANSITIONS: Dict[int, Tuple[str, int, int, int, int, int]] = {
    CONFIGURE: ('configure', UNCONFIGURED, State.TRANSITION_STATE_CONFIGURING, INACTIVE,
                UNCONFIGURED, Transition.TRANSITION_ON_CONFIGURE_SUCCESS),
    CLEANUP: ('cleanup', INACTIVE, State.TRANSITION_STATE_CLEANINGUP, UNCONFIGURED, INACTIVE,
              Transition.TRANSITION_ON_CLEANUP_SUCCESS),
    ACTIVATE: ('activate', INACTIVE, State.TRANSITION_STATE_ACTIVATING, ACTIVE, INACTIVE,
               Transition.TRANSITION_ON_ACTIVATE_SUCCESS),
    DEACTIVATE: ('deactivate', ACTIVE, State.TRANSITION_STATE_DEACTIVATING, INACTIVE, ACTIVE,
                 Transition.TRANSITION_ON_DEACTIVATE_SUCCESS),
    **{tid: ('shutdown', start, State.TRANSITION_STATE_SHUTTINGDOWN, FINALIZED, FINALIZED,
             Transition.TRANSITION_ON_SHUTDOWN_SUCCESS) for start, tid in SHUTDOWN.items()},
}
# a callback's result -> offset of its transition id (on_..._success, _failure, _error)
RESULT_OFFSET = {TransitionCallbackReturn.SUCCESS: 0, TransitionCallbackReturn.FAILURE: 1,
                 TransitionCallbackReturn.ERROR: 2}


def resolve(state: int, transition_id: int, label: str) -> Optional[int]:
    """Return the transition a request names if the state has it (by label first), else None."""
    for tid, (name, start, *_rest) in TRANSITIONS.items():
        if start == state and (name == label if label else tid == transition_id):
            return tid
    return None


def outcome(transition_id: int, result, error_result=None) -> int:
    """Return the primary state a transition ends in, given its callbacks' results."""
    _, start, _, goal, on_failure, _ = TRANSITIONS[transition_id]
    if result == TransitionCallbackReturn.SUCCESS:
        return goal
    if result == TransitionCallbackReturn.FAILURE:
        return on_failure
    return UNCONFIGURED if error_result == TransitionCallbackReturn.SUCCESS else FINALIZED


class ManagedNode(LifecycleNode):
    """
    A LifecycleNode serving the lifecycle services on the public API.

    Drive it with ``change(transition_id)`` (the services do); the current
    primary state is ``lifecycle_state``; ``finalized`` is set once the node
    reaches the finalized state (shutdown, or an error it did not recover from).
    """

    def __init__(self, node_name: str, **kwargs):
        # Set before the mixin registers the callbacks: a callback that raises
        # is logged with its traceback (rclpy turns it into ERROR silently), and
        # on_error's result, which decides where an error ends (unconfigured or
        # finalized) and trigger_* does not return, is kept.
        for name in ('on_configure', 'on_cleanup', 'on_activate', 'on_deactivate',
                     'on_shutdown', 'on_error'):
            setattr(self, name, self._logged(name, getattr(self, name)))
        self._error_result = None
        super().__init__(node_name, enable_communication_interface=False, **kwargs)
        self.lifecycle_state = UNCONFIGURED
        self.finalized = threading.Event()
        self._change_lock = threading.Lock()
        self._pub_transition = self.create_publisher(TransitionEvent, '~/transition_event', 10)
        self.create_service(ChangeState, '~/change_state', self._on_change_state)
        self.create_service(GetState, '~/get_state', self._on_get_state)
        self.create_service(GetAvailableStates, '~/get_available_states',
                            self._on_get_available_states)
        self.create_service(GetAvailableTransitions, '~/get_available_transitions',
                            self._on_get_available_transitions)
        self.create_service(GetAvailableTransitions, '~/get_transition_graph',
                            self._on_get_transition_graph)

    def _logged(self, name: str, callback):
        def run(state):
            try:
                result = callback(state)
            except Exception:  # noqa: BLE001 - the transition fails, the node stays up
                self.get_logger().error(f'lifecycle: {name} failed\n' + traceback.format_exc())
                result = TransitionCallbackReturn.ERROR
            if name == 'on_error':
                self._error_result = result
            return result
        return run

    @property
    def lifecycle_label(self) -> str:
        return LABELS[self.lifecycle_state]

    def change(self, transition_id: int, label: str = ''):
        """Run a transition; return its callback's result, or None if the state has no such one."""
        with self._change_lock:
            state = self.lifecycle_state
            tid = resolve(state, transition_id, label)
            if tid is None:
                self.get_logger().warning(
                    f'lifecycle: transition {label or transition_id} refused in state '
                    f'{LABELS[state]!r} (it has {self._available(state)})')
                return None
            name, start, middle, _, _, first = TRANSITIONS[tid]
            self._event(tid, name, start, middle)
            self._error_result = None
            trigger = {CONFIGURE: self.trigger_configure, CLEANUP: self.trigger_cleanup,
                       ACTIVATE: self.trigger_activate, DEACTIVATE: self.trigger_deactivate
                       }.get(tid, self.trigger_shutdown)
            result = trigger()
            end = outcome(tid, result, self._error_result)
            last = result
            if result == TransitionCallbackReturn.ERROR:
                self._event(first + 2, 'error', middle, ERRORPROCESSING)
                middle = ERRORPROCESSING
                first = Transition.TRANSITION_ON_ERROR_SUCCESS
                last = self._error_result
            self._event(first + RESULT_OFFSET.get(last, 2), str(getattr(last, 'name', last)),
                        middle, end)
            self.lifecycle_state = end
            if end == FINALIZED:
                self.finalized.set()
            return result

    @staticmethod
    def _available(state: int) -> str:
        names = [name for name, start, *_ in TRANSITIONS.values() if start == state]
        return ', '.join(names) or 'none'

    def _event(self, tid: int, label: str, start: int, goal: int) -> None:
        msg = TransitionEvent()
        msg.timestamp = self.get_clock().now().nanoseconds
        msg.transition = Transition(id=tid, label=label)
        msg.start_state = State(id=start, label=LABELS[start])
        msg.goal_state = State(id=goal, label=LABELS[goal])
        self._pub_transition.publish(msg)

    # -- the services -----------------------------------------------------------
    def _on_change_state(self, request, response):
        result = self.change(request.transition.id, request.transition.label)
        response.success = result == TransitionCallbackReturn.SUCCESS
        return response

    def _on_get_state(self, request, response):
        response.current_state = State(id=self.lifecycle_state, label=self.lifecycle_label)
        return response

    def _on_get_available_states(self, request, response):
        response.available_states = [State(id=i, label=s) for i, s in LABELS.items()]
        return response

    @staticmethod
    def _descriptions(state: Optional[int]):
        return [TransitionDescription(transition=Transition(id=tid, label=name),
                                      start_state=State(id=start, label=LABELS[start]),
                                      goal_state=State(id=middle, label=LABELS[middle]))
                for tid, (name, start, middle, *_rest) in TRANSITIONS.items()
                if state is None or start == state]

    def _on_get_available_transitions(self, request, response):
        response.available_transitions = self._descriptions(self.lifecycle_state)
        return response

    def _on_get_transition_graph(self, request, response):
        response.available_transitions = self._descriptions(None)
        return response
