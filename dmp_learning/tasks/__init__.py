"""Tasks: what a learning run optimises (ROS-free).  The interface is :mod:`dmp_learning.tasks.base`.

Built-in tasks (the learner's parameter ``task``)
    ``circle``
        :class:`~dmp_learning.tasks.circle.CircleTask`: the wrist along the circle fitted to the initial motion
        (Sec. IV-B).
    ``viapoint``
        :class:`~dmp_learning.tasks.viapoint.ViaPoints`: the tool through via-points at given times, optionally
        to a goal (Sec. IV-A for any robot).
    ``track``
        :class:`~dmp_learning.tasks.track.TrackTask`: follow a time-indexed tool or joint path from a CSV file or
        a bag.
    ``external``
        ``dmp_learning.tasks.external:ExternalTask`` (imported when asked for).
    ``package.module:Name``
        A :class:`~dmp_learning.tasks.base.Task` subclass of the user's own, importable from ``PYTHONPATH``.

Settings (the learner's ``task_params`` and ``task_file``): :func:`task_settings` reads them; a built-in task
refuses a setting it does not know, naming it and listing those it accepts.  Usage::

    task = make_task(spec, TaskContext.from_dmp(dmp, robot), task_settings(task_params, task_file))
"""
from __future__ import annotations

from pathlib import Path

from .base import Evaluation, Rollout, Task, TaskContext
from .common import check_settings, load_object, one_line

#: Built-in task names -> ``module:class``, imported only when asked for.
BUILTIN = {
    "circle": "dmp_learning.tasks.circle:CircleTask",
    "viapoint": "dmp_learning.tasks.viapoint:ViaPoints",
    "track": "dmp_learning.tasks.track:TrackTask",
    "external": "dmp_learning.tasks.external:ExternalTask",
}

__all__ = ["BUILTIN", "Evaluation", "Rollout", "Task", "TaskContext", "make_task", "task_class", "task_settings"]


def task_class(spec):
    """The class a task spec names: a built-in name or ``package.module:Name`` (one-line ValueErrors)."""
    if not isinstance(spec, str) or not spec.strip():
        raise ValueError(f"task must be one of {', '.join(map(repr, BUILTIN))} or 'package.module:Name', "
                         f"got {spec!r}")
    spec = spec.strip()
    if spec in BUILTIN:
        try:
            return load_object(BUILTIN[spec], "task")
        except ValueError as exc:
            why = f"{type(exc.__cause__).__name__}: {one_line(exc.__cause__)}" if exc.__cause__ else str(exc)
            raise ValueError(f"task {spec!r} needs {BUILTIN[spec]}, which cannot be loaded ({why})") from exc
    if ":" not in spec:
        raise ValueError(f"task must be one of {', '.join(map(repr, BUILTIN))} or 'package.module:Name' (a Task "
                         f"subclass of your own), got {spec!r}")
    cls = load_object(spec, "task")
    if not isinstance(cls, type):
        raise ValueError(f"task {spec!r} is a {type(cls).__name__}, not a class (a Task subclass)")
    evaluate = getattr(cls, "evaluate", None)
    if not callable(evaluate) or evaluate is Task.evaluate:
        why = "does not implement evaluate" if issubclass(cls, Task) else "is not a Task subclass (it has no " \
            "evaluate method)"
        raise ValueError(f"task {spec!r}: {cls.__name__} {why}; see dmp_learning.tasks.base")
    return cls


def make_task(spec, context, params=None):
    """The task ``spec`` names (built-in or ``package.module:Name``), built for ``context`` with ``params``.

    Parameters
    ----------
    spec : str
        ``"circle"``, ``"viapoint"``, ``"track"``, ``"external"`` or ``"package.module:Name"``.
    context : TaskContext
        The robot, the model and its initial motion (:meth:`TaskContext.from_dmp`).
    params : dict, optional
        The task's settings (:func:`task_settings`).

    Returns
    -------
    Task
        Built with ``cls.from_params(context, **params)``.

    Raises
    ------
    ValueError
        One line: unknown task, a module that cannot be imported (with the ImportError's text), no such class,
        not a Task, an unknown setting of a built-in (naming it and listing the accepted ones), bad settings.
    """
    cls = task_class(spec)
    params = dict(params or {})
    label = spec.strip()
    accepted = getattr(cls, "SETTINGS", None)
    if accepted is not None:
        check_settings(label, params, accepted)
    try:
        task = cls.from_params(context, **params) if hasattr(cls, "from_params") else cls(**params)
    except TypeError as exc:          # settings the class's constructor does not take
        raise ValueError(f"task {label!r}: the settings in task_params/task_file do not fit "
                         f"{cls.__name__} ({one_line(exc)})") from exc
    except ValueError as exc:
        text = one_line(exc)
        raise ValueError(text if text.startswith("task ") else f"task {label!r}: {text}") from exc
    if not callable(getattr(task, "evaluate", None)):
        raise ValueError(f"task {label!r}: {cls.__name__}.from_params returned a {type(task).__name__}, which has "
                         f"no evaluate method")
    return task


def task_settings(task_params_text="", task_file=""):
    """The task's settings: the YAML file ``task_file`` (a mapping), overridden entry by entry by
    ``task_params_text``.

    ``task_params_text`` is either YAML text of a mapping (``"{points: [[0.5, 0, 0.6]], times: [1.0]}"``, as
    in a parameter file), or ``name=value`` pairs separated by commas outside brackets, each value YAML
    (``"points=[[0.5, 0, 0.6]], times=[1.0]"``): the form that survives ``ros2 run ... -p task_params:=...``,
    where rcl parses a value that looks like a mapping as one and refuses it.  Empty strings give no settings.
    Raises a one-line ValueError naming ``task_params`` or ``task_file``.
    """
    settings = {}
    if task_file:
        path = Path(task_file)
        try:
            text = path.read_text()
        except OSError as exc:
            raise ValueError(f"task_file {str(path)!r} cannot be read ({exc.strerror or one_line(exc)})") from exc
        settings.update(_mapping(text, f"task_file {str(path)!r}"))
    if isinstance(task_params_text, dict):
        settings.update(_mapping(task_params_text, "task_params"))
    elif task_params_text is not None and str(task_params_text).strip():
        text = str(task_params_text).strip()
        settings.update(_mapping(text if text.startswith("{") else _pairs(text), "task_params"))
    return settings


def _pairs(text):
    """``"a=1, b=[1, 2]"`` -> ``{"a": 1, "b": [1, 2]}`` (commas inside brackets or braces do not split)."""
    import yaml

    items, depth, start = [], 0, 0
    for i, ch in enumerate(text + ","):
        if ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            items.append(text[start:i].strip())
            start = i + 1
    out = {}
    for item in filter(None, items):
        name, sep, value = item.partition("=")
        if not sep or not name.strip().isidentifier():
            raise ValueError(f"task_params must be YAML text of a mapping (\"{{timeout: 30.0}}\") or name=value pairs "
                             f"separated by commas (\"timeout=30.0, cost_topic=/score\"); got {item!r}")
        try:
            out[name.strip()] = yaml.safe_load(value) if value.strip() else None
        except yaml.YAMLError as exc:
            raise ValueError(f"task_params: the value of {name.strip()} is not valid YAML: "
                             f"{getattr(exc, 'problem', None) or one_line(exc)}") from exc
    return out


def _mapping(text, what):
    import yaml

    if isinstance(text, dict):
        data = text
    else:
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            where = getattr(exc, "problem_mark", None)
            at = f" at line {where.line + 1}, column {where.column + 1}" if where is not None else ""
            raise ValueError(f"{what} is not valid YAML{at}: {getattr(exc, 'problem', None) or one_line(exc)}") \
                from exc
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ValueError(f"{what} must be a YAML mapping of settings, e.g. \"{{points: [[0.5, 0, 0.6]], "
                         f"times: [1.0]}}\"; got a {type(data).__name__}")
    bad = [k for k in data if not isinstance(k, str)]
    if bad:
        raise ValueError(f"{what}: setting names must be strings, got {', '.join(map(repr, bad))}")
    return dict(data)
