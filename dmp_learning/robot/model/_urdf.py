"""URDF in: parsing a file or text with Pinocchio (quoting the parser's message), xacro files and their arguments."""
from __future__ import annotations

import os
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import pinocchio as pin


def _looks_like_path(text):
    return (text.lower().endswith(".urdf") or ".xacro" in text.lower() or os.sep in text
            or bool(os.altsep and os.altsep in text) or Path(text).exists())


def _split_xacro(robot):
    """``(path, mappings)`` of ``"file.xacro name:=value ..."`` (xacro's command-line form); a path alone
    (any file) gives ``(path, {})``."""
    import shlex

    text = os.fspath(robot)
    if isinstance(robot, os.PathLike) or Path(text).expanduser().exists() or ".xacro" not in text.lower():
        return Path(text).expanduser(), {}
    try:
        words = shlex.split(text)
    except ValueError as exc:
        raise ValueError(f"robot: cannot split {text!r} into a xacro file and its arguments: {exc}") from None
    mappings = {}
    for word in words[1:]:
        key, sep, value = word.partition(":=")
        if not sep or not key:
            raise ValueError(f"robot: xacro arguments after {words[0]} must be name:=value, got {word!r}")
        mappings[key] = value
    return Path(words[0]).expanduser(), mappings


def expand_xacro(path, mappings=None):
    """The URDF text of the xacro file ``path`` with the xacro arguments ``mappings`` (``{name: value}``).

    Raises ValueError if the file is missing, xacro is not installed, or xacro rejects the file (quoting it).
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"xacro file not found: {path}")
    try:
        import xacro
    except ImportError:
        raise ValueError(f"expanding {path} needs the xacro package (pip install xacro; on ROS: "
                         f"apt install ros-jazzy-xacro)") from None
    try:
        return xacro.process_file(str(path), mappings=dict(mappings or {})).toprettyxml(indent="  ")
    except Exception as exc:                    # xacro raises its own XacroException and plain Python errors
        raise ValueError(f"xacro could not expand {path}: {' '.join(str(exc).split()) or type(exc).__name__}") \
            from None


def urdf_robot_name(text):
    """The ``name`` of URDF text's ``<robot>`` element ("robot_description" if it has none)."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError:
        return "robot_description"
    return root.get("name") or "robot_description"


def _build_model(path=None, text=None, label=None):
    """``pinocchio.buildModelFromUrdf`` of the file ``path`` (or ``buildModelFromXML`` of the URDF ``text``,
    named ``label`` in messages) with the parser's own message in the error.

    urdfdom reports why a file is rejected on the C-level stderr only, so file descriptor 2 is redirected to a
    temporary file for the duration of the call (anything written there on success is passed on to stderr).
    The redirection is process-wide: whatever other threads write to fd 2 meanwhile is passed on after the call
    (or, if the file is rejected, quoted in the error message).
    """
    if text is None:
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"URDF file not found: {path}")
    with tempfile.TemporaryFile() as captured:
        sys.stderr.flush()
        saved = os.dup(2)
        try:
            os.dup2(captured.fileno(), 2)
            try:
                model = pin.buildModelFromUrdf(str(path)) if text is None else pin.buildModelFromXML(text)
                error = None
            except Exception as exc:  # pinocchio raises ValueError/RuntimeError depending on the failure
                model, error = None, exc
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        captured.seek(0)
        captured_text = captured.read().decode(errors="replace")
    if error is None:
        if captured_text:
            sys.stderr.write(captured_text)
        return model
    lines = (line.strip() for line in captured_text.splitlines())
    messages = [_xml_error(path, text)] + [line.removeprefix("Error:").strip() for line in lines
                                           if line and not line.startswith("at line ")]
    detail = "; ".join(m for m in messages if m) or str(error)
    what = f"URDF file {path}" if text is None else (f"the URDF of {label}" if label else "the URDF text")
    raise ValueError(f"could not parse {what}: {detail} ({error})") from error


def _xml_error(path, text=None):
    try:
        ET.parse(path) if text is None else ET.fromstring(text)
    except ET.ParseError as exc:
        return f"XML syntax error: {exc}"
    return ""
