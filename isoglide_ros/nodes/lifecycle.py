"""The package's managed nodes (rclpy.lifecycle): configure, activate, deactivate, cleanup.

A subclass implements ``configure()`` (validate, load the robot, create what it publishes:
nothing is published yet), ``activate()``, ``deactivate()`` and ``cleanup()``; an
IsoglideError raised by one fails the transition with its reason logged and kept in
``failure`` (rclpy would turn any exception into an ERROR, silently). The lifecycle
services (``ros2 lifecycle set /node configure``, ...) drive them; with ``autostart`` the
node configures and activates itself (``ros2 run`` as one command), and a failure stops the
start with the reason. Publishers made with ``create_lifecycle_publisher`` publish only
while active.
"""

from collections.abc import Callable
from typing import Any

from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn

from isoglide_ros.errors import IsoglideError, ParameterError

SUCCESS, FAILURE = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE


class ManagedNode(LifecycleNode):
    """A LifecycleNode whose transitions are the subclass's configure/activate/deactivate/
    cleanup; `kwargs` go to rclpy's Node."""

    def __init__(self, name: str, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self.failure = ''
        self.active = False

    # --- what a subclass does -------------------------------------------------------

    def configure(self) -> None:
        """Validate the parameters, load the robot, create publishers (inactive)."""

    def activate(self) -> None:
        """Start publishing (the lifecycle publishers are enabled already)."""

    def deactivate(self) -> None:
        """Stop publishing (the lifecycle publishers are still enabled)."""

    def cleanup(self) -> None:
        """Undo configure."""

    # --- the transitions ----------------------------------------------------------------

    def start(self, autostart: bool) -> None:
        """Configure and activate now if `autostart`; ParameterError with the reason if a
        transition fails."""
        if not autostart:
            self.get_logger().info('waiting for the lifecycle transitions (autostart false)')
            return
        for trigger in (self.trigger_configure, self.trigger_activate):
            if trigger() != SUCCESS:
                raise ParameterError(self.failure or f'{trigger.__name__} failed')

    def _run(self, step: Callable[[], None], what: str) -> TransitionCallbackReturn:
        try:
            step()
        except IsoglideError as error:
            self.failure = f'{what}: {error}'
            self.get_logger().error(f'cannot {what}: {error}')
            return FAILURE
        self.failure = ''
        return SUCCESS

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        result = self._run(self.configure, 'configure')
        return super().on_configure(state) if result == SUCCESS else result

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        result = super().on_activate(state)      # the publishers first: activate publishes
        if result != SUCCESS:
            return result
        self.active = True
        result = self._run(self.activate, 'activate')
        if result != SUCCESS:
            self.active = False
            super().on_deactivate(state)
        return result

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        result = self._run(self.deactivate, 'deactivate')   # may publish (a stop) first
        self.active = False
        return super().on_deactivate(state) if result == SUCCESS else result

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        result = self._run(self.cleanup, 'clean up')
        return super().on_cleanup(state) if result == SUCCESS else result

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self.active:
            self._run(self.deactivate, 'deactivate')
            self.active = False
        self._run(self.cleanup, 'clean up')
        return super().on_shutdown(state)

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.get_logger().error(f'lifecycle error in state {state.label}: cleaning up')
        self.active = False
        self._run(self.cleanup, 'clean up')
        return SUCCESS

    def stop_before_exit(self) -> None:
        """What the process does before it leaves (Ctrl-C, SIGTERM): deactivate if active."""
        if self.active:
            self.trigger_deactivate()


def publisher(node: Any, *args: Any, **kwargs: Any) -> Any:
    """A publisher that publishes only while `node` is active, if it is a managed node."""
    create = getattr(node, 'create_lifecycle_publisher', node.create_publisher)
    return create(*args, **kwargs)


__all__ = ['ManagedNode', 'publisher']
