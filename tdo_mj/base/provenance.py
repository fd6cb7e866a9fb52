"""Where a number was made: the versions, the CPU and the numerical kernels a run used.

Two machines give bit-identical traces only when every computation that feeds them runs the
same code on the same inputs. What differs between makes of CPU is which kernel a library
dispatches at run time: OpenBLAS picks a core type (``Haswell`` on an AMD EPYC, ``SkylakeX``
on an AVX-512 Xeon; ``OPENBLAS_CORETYPE`` overrides it) for numpy's matrix products, and
numpy picks SIMD loops by the CPU's features (``NPY_DISABLE_CPU_FEATURES`` masks some).
MuJoCo is compiled for a fixed instruction set, but its version changes its arithmetic.

- :func:`fingerprint` — everything above, as strings (recorded in every recording's
  metadata, ``metrics.json``, golden traces and the report).
- :func:`numerics_key` — the part of a fingerprint that decides the arithmetic; two runs
  with equal keys are expected to agree bit for bit (docs/theory.md §14).
"""

import json
import os
import platform
from functools import cache

import mujoco
import numpy as np

from tdo_mj import __version__

# the fields of a fingerprint that decide the arithmetic (bit-identical runs need all equal)
NUMERICS = ("mujoco", "numpy", "scipy", "python", "machine", "libc", "cpu", "blas",
            "blas_core", "numpy_simd")
KERNEL_ENV = ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES", "NPY_ENABLE_CPU_FEATURES")


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _blas() -> tuple[str, str]:
    """out: (each BLAS library loaded and its version, their core types) — numpy's and
    scipy's (each wheel bundles its own OpenBLAS), both loaded first so the answer does not
    depend on what was imported before, sorted so it does not depend on load order."""
    try:
        import scipy.linalg  # noqa: F401 - loads scipy's BLAS beside numpy's
        from threadpoolctl import threadpool_info
    except ImportError:  # pragma: no cover - core dependencies
        return "unknown", "unknown"
    libs = sorted({(f"{i.get('internal_api')} {i.get('version')}",
                    str(i.get("architecture") or "unknown"))
                   for i in threadpool_info() if i.get("user_api") == "blas"})
    if not libs:
        return "none", "none"
    return (" + ".join(lib for lib, _ in libs),
            " + ".join(sorted({core for _, core in libs})))


def _numpy_simd() -> str:
    """out: the SIMD feature groups numpy dispatches to on this CPU (after any mask)."""
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    except ImportError:  # pragma: no cover - numpy < 2
        return "unknown"
    return " ".join(f for f in __cpu_dispatch__ if __cpu_features__.get(f)) or "baseline"


@cache
def fingerprint() -> dict[str, str]:
    """in: nothing.  out: {field: string} — the versions (tdo_mj, mujoco, numpy, scipy,
    python), the machine (arch, libc, CPU model, OS) and the kernels numpy runs (BLAS and its
    core type, numpy's dispatched SIMD groups), plus any kernel-selecting environment
    variable that is set."""
    import scipy

    blas, core = _blas()
    libc = " ".join(platform.libc_ver()) or "unknown"
    fp = {"tdo_mj": __version__, "mujoco": mujoco.__version__, "numpy": np.__version__,
          "scipy": scipy.__version__, "python": platform.python_version(),
          "machine": platform.machine(), "libc": libc, "cpu": _cpu_model(),
          "os": platform.platform(), "blas": blas, "blas_core": core,
          "numpy_simd": _numpy_simd()}
    for k in KERNEL_ENV:
        if os.environ.get(k):
            fp[f"env {k}"] = os.environ[k]
    return fp


def numerics_key(fp: dict[str, str]) -> tuple[str, ...]:
    """in: a fingerprint (this machine's or a recording's).  out: the fields that decide
    the arithmetic, in :data:`NUMERICS` order ("?" for a field the fingerprint lacks)."""
    return tuple(str(fp.get(k, "?")) for k in NUMERICS)


def differences(a: dict[str, str], b: dict[str, str]) -> list[str]:
    """out: 'field: a → b' for each numerics field where two fingerprints differ."""
    return [f"{k}: {a.get(k, '?')} → {b.get(k, '?')}" for k in NUMERICS
            if str(a.get(k, "?")) != str(b.get(k, "?"))]


def summary(fp: dict[str, str] | None = None) -> str:
    """out: one line — 'MuJoCo 4.2.0, numpy 2.4.6 (openblas 0.3.31 Haswell), Python 3.11.7 on
    AMD EPYC (x86_64)'."""
    fp = fp or fingerprint()
    return (f"MuJoCo {fp.get('mujoco')}, numpy {fp.get('numpy')} ({fp.get('blas')} "
            f"{fp.get('blas_core')}), scipy {fp.get('scipy')}, Python {fp.get('python')} on "
            f"{fp.get('cpu')} ({fp.get('machine')})")


def made_with(fp: dict[str, str] | None = None) -> str:
    """out: one line for a document's or a file's header — 'tdo_mj 0.1.0 with ' and
    :func:`summary`."""
    fp = fp or fingerprint()
    return f"tdo_mj {fp.get('tdo_mj')} with {summary(fp)}"


def as_json(fp: dict[str, str] | None = None) -> str:
    """out: a fingerprint (default this machine's) as compact JSON, keys sorted — the form
    recordings' string-only metadata carry."""
    return json.dumps(fp if fp is not None else fingerprint(), sort_keys=True,
                      separators=(",", ":"))


def parse(value) -> dict[str, str]:
    """in: a recorded fingerprint — a dict, its JSON text, or nothing (a file made before
    fingerprints were recorded).  out: the dict ({} when absent or unreadable)."""
    if isinstance(value, dict):
        return {str(k): str(v) for k, v in value.items()}
    if isinstance(value, bytes):
        value = value.decode("utf-8", "replace")
    if isinstance(value, str) and value.strip():
        try:
            d = json.loads(value)
        except json.JSONDecodeError:
            return {}
        return {str(k): str(v) for k, v in d.items()} if isinstance(d, dict) else {}
    return {}


def figure_metadata(fp: dict[str, str] | None = None) -> dict[str, str]:
    """out: PNG text chunks for ``savefig(metadata=...)``: the summary line and the whole
    fingerprint (JSON), so a figure says what made it."""
    fp = fp or fingerprint()
    return {"Software": f"tdo_mj {fp.get('tdo_mj')}", "Source": summary(fp),
            "tdo_mj.fingerprint": as_json(fp)}


def main(argv: list[str] | None = None) -> int:
    """``python -m tdo_mj.base.provenance [--lock requirements/lock.txt]``: print this machine's
    fingerprint (the summary line, then JSON) and, with ``--lock``, every installed package
    whose version differs from the lock file's pin (what a stage of ``.ci/run`` ran with)."""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m tdo_mj.base.provenance", description=main.__doc__)
    ap.add_argument("--lock", help="a requirements/constraints file of name==version pins")
    a = ap.parse_args(argv)
    print(made_with())
    print(json.dumps(fingerprint(), indent=1, sort_keys=True))
    if a.lock:
        diff = lock_differences(a.lock)
        print(f"installed versions vs {a.lock}: "
              + ("all as pinned" if not diff else f"{len(diff)} differ"))
        for line in diff:
            print(f"  {line}")
    return 0


def lock_differences(lock: str) -> list[str]:
    """in: a lock file (``name==version`` lines, optionally ``; marker``).  out:
    'name: pinned → installed' for each pin that applies here and is not what is installed
    ('not installed' for a pinned package that is absent)."""
    from importlib import metadata

    try:
        from packaging.markers import Marker
    except ImportError:  # pragma: no cover - packaging comes with pytest and matplotlib
        Marker = None
    out = []
    with open(lock, encoding="utf-8") as f:
        for raw in f:
            line = raw.split("#", 1)[0].strip()
            if "==" not in line:
                continue
            req, _, marker = line.partition(";")
            if marker.strip() and Marker is not None and not Marker(marker.strip()).evaluate():
                continue
            name, _, pinned = req.partition("==")
            name, pinned = name.strip(), pinned.strip()
            try:
                have = metadata.version(name)
            except metadata.PackageNotFoundError:
                have = "not installed"
            if have != pinned:
                out.append(f"{name}: {pinned} → {have}")
    return out


if __name__ == "__main__":
    raise SystemExit(main())
