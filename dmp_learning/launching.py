"""What the launch files share (imported by them only: it needs ROS 2's ``launch``, which the package's own
nodes and commands do not).

:func:`stop_with` ends a launch when its main node ends, and makes ``ros2 launch`` exit non-zero when that
node failed (``ros2 launch`` otherwise returns 0 whatever its processes did).
"""
from __future__ import annotations


def stop_with(node, what):
    """An event handler: when ``node`` exits, shut the launch down; an exit code other than 0 becomes an error
    of the launch (logged with ``what``, and ``ros2 launch`` returns 1)."""
    from launch.actions import EmitEvent, RegisterEventHandler
    from launch.event_handlers import OnProcessExit
    from launch.events import Shutdown

    def on_exit(event, context):
        if event.returncode != 0:
            raise RuntimeError(f"{what} exited with code {event.returncode} (its log above says why)")
        return [EmitEvent(event=Shutdown(reason=f"{what} finished"))]

    return RegisterEventHandler(OnProcessExit(target_action=node, on_exit=on_exit))
