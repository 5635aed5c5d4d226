"""The `device` preset's parameters, kept on disk between runs.

Computing them builds the device meshes with trimesh, whose import alone takes most of a
second; the result depends only on the geometry code, its data and trimesh, so it is stored
under the user's cache folder (``$XDG_CACHE_HOME/gyroviz``, else ``~/.cache/gyroviz``) in a
file named by a hash of exactly those. A missing, unreadable or foreign file is computed
again; a folder that cannot be written only costs the time.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from importlib import metadata
from pathlib import Path

from gyroviz.core.params import Params

_PACKAGE = Path(__file__).parent
# what the default device's parameters are computed from
_SOURCES = ("geometry", "assets", "core/params.py")


def _key() -> str:
    digest = hashlib.sha256()
    for name in _SOURCES:
        root = _PACKAGE / name
        files = sorted(root.rglob("*")) if root.is_dir() else [root]
        for path in files:
            if path.is_file() and "__pycache__" not in path.parts:
                digest.update(str(path.relative_to(_PACKAGE)).encode())
                digest.update(path.read_bytes())
    for dist in ("trimesh", "manifold3d", "numpy"):
        try:
            digest.update(f"{dist}={metadata.version(dist)}".encode())
        except metadata.PackageNotFoundError:
            digest.update(f"{dist}=none".encode())
    return digest.hexdigest()[:20]


def cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "gyroviz"


def device_params() -> Params:
    """`gyroviz.geometry.device_params()` of the default geometry, from the cache when current."""
    path = cache_dir() / f"device-params-{_key()}.json"
    with contextlib.suppress(Exception):  # any damage to a cache file means: compute again
        return Params.from_dict(json.loads(path.read_text()), source=str(path))
    from gyroviz.geometry import device_params as compute

    params = compute()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps(params.to_dict()))  # repr floats: read back bit for bit
        os.replace(tmp, path)
    except OSError:
        pass
    return params
