"""What the launch files share (imported by them only: it needs ROS 2's ``launch``, which the package's own
nodes and commands do not).

:func:`stop_with` ends a launch when its main node ends, and makes ``ros2 launch`` exit non-zero when that
node failed (``ros2 launch`` otherwise returns 0 whatever its processes did); :func:`end_with` chooses between
that and ending only some of the launch's nodes (a file included from a user's bringup must not end it).
:func:`given` and :func:`joint_list` pass optional arguments on only when they are set.  :func:`blas_threads`
gives every node of a launch the thread count of its ``blas_threads`` argument.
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


def end_with(node, what, shutdown=True, also=()):
    """When ``node`` exits: with ``shutdown``, :func:`stop_with` (the whole launch ends); without, only the
    processes of ``also`` are stopped (the rest of the launch, e.g. a robot's bringup, keeps running) and the
    exit is logged, an error if its code is not 0."""
    if shutdown:
        return stop_with(node, what)
    import signal

    from launch.actions import EmitEvent, LogInfo, RegisterEventHandler
    from launch.event_handlers import OnProcessExit
    from launch.events import matches_action
    from launch.events.process import SignalProcess

    def on_exit(event, context):
        verdict = ("finished" if event.returncode == 0
                   else f"exited with code {event.returncode} (its log above says why)")
        # SIGINT (what Ctrl-C sends), which each node answers by stopping cleanly; launch's ShutdownProcess would
        # also arm its escalation timers, which fire even after a clean exit and hold the launch up
        running = [a for a in also if a.process_details is not None]
        return [LogInfo(msg=f"{what} {verdict}; stopping this file's nodes, the rest of the launch keeps running")] + \
            [EmitEvent(event=SignalProcess(signal_number=signal.SIGINT, process_matcher=matches_action(a)))
             for a in running]

    return RegisterEventHandler(OnProcessExit(target_action=node, on_exit=on_exit))


def true_or_false(context, name):
    """The launch argument ``name`` as a bool; RuntimeError naming it unless it is true or false."""
    from launch.substitutions import LaunchConfiguration

    text = LaunchConfiguration(name).perform(context).strip().lower()
    if text not in ("true", "false"):
        raise RuntimeError(f"{name}: expected true or false, got {text!r}")
    return text == "true"


#: the launch argument every launch file declares for :func:`blas_threads`
BLAS_THREADS_ARG = ("1", "BLAS/OpenMP threads of each node process (default 1: the nodes share the cores); 0: the "
                         "libraries' own choice (OPENBLAS_NUM_THREADS etc., else one per core)")


def blas_threads(context, name="blas_threads"):
    """For an OpaqueFunction placed before the nodes: ``DMP_LEARNING_BLAS_THREADS`` from the launch argument
    ``name``, checked, for every process started after it (:mod:`dmp_learning.runtime.threads`)."""
    from launch.actions import SetEnvironmentVariable
    from launch.substitutions import LaunchConfiguration

    from ..runtime.threads import VARIABLE, parse_threads

    try:
        n = parse_threads(LaunchConfiguration(name).perform(context), name)
    except ValueError as exc:
        raise RuntimeError(str(exc)) from None
    return [SetEnvironmentVariable(VARIABLE, str(n))]


def given(context, *names):
    """The launch arguments among ``names`` that were set to something other than "" (performed to strings),
    so an empty argument leaves the node's parameter file or default in force."""
    from launch.substitutions import LaunchConfiguration

    values = {name: LaunchConfiguration(name).perform(context) for name in names}
    return {name: value for name, value in values.items() if value.strip()}


def joint_list(context, name="joints", model="model"):
    """``{"joints": [...]}`` for the sims and generators of a launch: the comma-separated launch argument
    ``name``, or, when it is empty, the joints of the model file (so that a sim of a URDF with a gripper
    simulates exactly the model's joints, as its generator drives them); {} without either."""
    text = given(context, name).get(name, "")
    joints = [j.strip() for j in text.strip("[]").split(",") if j.strip()]
    path = given(context, model).get(model, "")
    if not joints and path:
        from ..core.dmp import Dmp
        try:
            joints = list(Dmp.load(path).joint_names)
        except (OSError, ValueError):
            joints = []                         # the nodes themselves say what is wrong with the model
    return {"joints": joints} if joints else {}
