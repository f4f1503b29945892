"""The DMP model file: a dict of plain values, written as YAML (``.yaml``/``.yml``) or a NumPy archive (``.npz``).

Fields: ``format: dmp_learning.Dmp``, ``version`` (:data:`FORMAT_VERSION`), the weights ``theta`` (Eq. 2) and
``theta_e`` (Eq. 5), ``y0``, ``yd0``, ``goal``, ``tau``, ``dt``, ``n_steps``, the gains ``alpha_z``, ``beta_z``
(Eq. 1) and ``alpha_x`` (the canonical system), the kernels' ``overlap``, ``joint_names`` and ``metadata``
(for example the coordination matrix ``k_co`` of a learned model).  Files written before ``yd0`` was stored
load at rest.  The functions take the class to build, so this module needs none of the others.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .. import kernels
from ._response import ALPHA_Z

FORMAT = "dmp_learning.Dmp"
FORMAT_VERSION = 1


def to_dict(dmp):
    """The fields of ``dmp`` as plain Python values (lists, floats, strings), ready for YAML."""
    return {
        "format": FORMAT, "version": FORMAT_VERSION,
        "theta": dmp.theta.tolist(), "theta_e": dmp.theta_e.tolist(),
        "y0": dmp.y0.tolist(), "yd0": dmp.yd0.tolist(), "goal": dmp.goal.tolist(), "tau": dmp.tau,
        "dt": dmp.dt,
        "n_steps": dmp.n_steps, "alpha_z": dmp.alpha_z, "beta_z": dmp.beta_z, "alpha_x": dmp.alpha_x,
        "overlap": dmp.overlap, "joint_names": list(dmp.joint_names), "metadata": dmp.metadata,
    }


def from_dict(cls, data, source="model"):
    """The ``cls`` instance of a dict written by :func:`to_dict`; ``source`` names it in error messages."""
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f"{source} is not a dmp_learning DMP model (missing format: {FORMAT})")
    if data.get("version") != FORMAT_VERSION:
        raise ValueError(f"{source} has model version {data.get('version')!r}; this code reads "
                         f"version {FORMAT_VERSION}")
    required = ("theta", "y0", "goal", "tau", "dt", "n_steps")
    missing = [k for k in required if k not in data]
    if missing:
        raise ValueError(f"{source} lacks the field(s) {', '.join(missing)}")
    theta = np.asarray(data["theta"], dtype=float)
    theta_e = np.asarray(data.get("theta_e") or np.zeros((theta.shape[0], 0)), dtype=float)
    if theta_e.size == 0:
        theta_e = np.zeros((theta.shape[0], 0))
    return cls(theta=theta, theta_e=theta_e, y0=data["y0"], goal=data["goal"], tau=data["tau"],
               dt=data["dt"], n_steps=data["n_steps"], alpha_z=data.get("alpha_z", ALPHA_Z),
               beta_z=data.get("beta_z"), alpha_x=data.get("alpha_x", kernels.ALPHA_X),
               overlap=data.get("overlap", kernels.OVERLAP), joint_names=data.get("joint_names"),
               metadata=dict(data.get("metadata") or {}), yd0=data.get("yd0"))


def save(dmp, path):
    """Write ``dmp`` to ``path``: YAML for ``.yaml``/``.yml``, NumPy archive for ``.npz``.  Returns the path."""
    path = Path(path)
    data = to_dict(dmp)
    if path.suffix in (".yaml", ".yml"):
        import yaml
        path.write_text(yaml.safe_dump(data, sort_keys=False))
    elif path.suffix == ".npz":
        arrays = {k: np.asarray(v) for k, v in data.items() if k not in ("metadata", "joint_names", "format")}
        np.savez(path, format=FORMAT, joint_names=np.array(dmp.joint_names),
                 metadata=json.dumps(dmp.metadata), **arrays)
    else:
        raise ValueError(f"path must end in .yaml, .yml or .npz, got {path.name!r}")
    return path


def load(cls, path):
    """Read a ``cls`` written by :func:`save` (YAML or npz)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"path {str(path)!r} is not a readable file")
    if path.suffix in (".yaml", ".yml"):
        import yaml
        try:
            data = yaml.safe_load(path.read_text())
        except yaml.YAMLError as exc:
            raise ValueError(f"{path} is not valid YAML: {exc}") from exc
    elif path.suffix == ".npz":
        try:
            with np.load(path, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}
        except (OSError, ValueError) as exc:
            raise ValueError(f"{path} is not a readable .npz archive: {exc}") from exc
        data = {k: (v.item() if v.ndim == 0 else v) for k, v in data.items()}
        data["metadata"] = json.loads(data.get("metadata", "{}"))
        data["joint_names"] = [str(n) for n in data.get("joint_names", [])] or None
        data["theta_e"] = data.get("theta_e")
        if data["theta_e"] is not None:
            data["theta_e"] = np.asarray(data["theta_e"]).tolist()
    else:
        raise ValueError(f"path must end in .yaml, .yml or .npz, got {path.name!r}")
    return from_dict(cls, data, source=str(path))
