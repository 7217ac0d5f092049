r"""The Monte-Carlo study's checkpoint: the finished units, data only.

One ``.npz`` (:data:`CHECKPOINT_NAME` in the study's folder): a JSON ``meta`` array (schema
:data:`SCHEMA`, the inputs' fingerprint, the unit keys and their rollout seconds) and one
float array ``u<i>`` per unit (its metrics, row by row); read with ``allow_pickle=False``,
written atomically after each unit (:func:`stewart_dyn.studies.robustness.study.run_study`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ...core.atomic import atomic_open
from ...core.exceptions import ConfigurationError

CHECKPOINT_NAME = "robustness_checkpoint.npz"
SCHEMA = "stewart-dyn robustness checkpoint v2"


def write_checkpoint(path: Path, key: str, done: dict[str, dict[str, np.ndarray]], metrics: tuple[str, ...]) -> None:
    """``done`` (unit key -> metric arrays, ``metrics`` of each and its ``seconds``) for the
    fingerprint ``key`` into ``path``, atomically (the file is whole or absent)."""
    meta = {"schema": SCHEMA, "fingerprint": key, "units": sorted(done),
            "seconds": {k: float(v["seconds"][0]) for k, v in done.items() if "seconds" in v}}
    arrays: dict[str, Any] = {"meta": np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)}
    for i, name in enumerate(meta["units"]):
        arrays[f"u{i}"] = np.stack([np.asarray(done[name][m], dtype=float) for m in metrics])
    with atomic_open(path) as fh:
        np.savez(fh, **arrays)


def read_checkpoint(path: Path, key: str, metrics: tuple[str, ...]) -> dict[str, dict[str, np.ndarray]]:
    """The finished units of a checkpoint written for the fingerprint ``key``, ``metrics``
    per unit.

    Raises
    ------
    ConfigurationError
        Not a robustness checkpoint (a pickle is never loaded), damaged, or written for
        other inputs (plants, nominal model, reference, design, seed or number format).
    """
    try:
        with np.load(path, allow_pickle=False) as files:
            meta = json.loads(files["meta"].tobytes().decode("utf-8"))
            if not isinstance(meta, dict) or meta.get("schema") != SCHEMA:
                raise ConfigurationError(f"checkpoint {path}: not a {SCHEMA!r} file")
            if meta.get("fingerprint") != key:
                raise ConfigurationError(f"checkpoint {path} was written for other inputs (plants, nominal "
                                         "model, reference, design, seed or number format); remove it or drop --resume")
            done = {}
            for i, name in enumerate(meta["units"]):
                a = files[f"u{i}"]
                if a.dtype != np.float64 or a.ndim != 2 or len(a) != len(metrics):
                    raise ConfigurationError(f"checkpoint {path}: array u{i} has shape {a.shape}")
                done[str(name)] = dict(zip(metrics, a))
                if name in meta.get("seconds", {}):
                    done[str(name)]["seconds"] = np.array([float(meta["seconds"][name])])
            return done
    except (OSError, ValueError, KeyError, EOFError) as exc:
        raise ConfigurationError(f"cannot read robustness checkpoint {path}: {exc!r}") from None


__all__ = ["CHECKPOINT_NAME", "SCHEMA", "read_checkpoint", "write_checkpoint"]
