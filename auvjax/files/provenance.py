"""Where a result came from: the CPU, the packages' versions and the code's commit (run folders, result pages)."""

from __future__ import annotations

import importlib.metadata
import os
import platform
import subprocess
from typing import Any

VERSIONED_PACKAGES = ("jax", "jaxlib", "flax", "optax", "chex", "orbax-checkpoint", "numpy", "matplotlib", "tyro")


def cpu_info() -> dict[str, Any]:
    """The CPU this runs on: model name, logical CPUs, AVX-512 (figures from AVX2 and AVX-512 cores differ 1.5-2x)."""
    info: dict[str, Any] = {"machine": platform.machine(), "processor": platform.processor(),
                            "logical_cpus": os.cpu_count()}
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            text = f.read()
        names = [line.split(":", 1)[1].strip() for line in text.splitlines() if line.startswith("model name")]
        info["model"] = names[0] if names else ""
        flags = next((line for line in text.splitlines() if line.startswith("flags")), "")
        info["avx512f"] = " avx512f" in flags
    except OSError:  # not Linux: the platform fields above are all there is
        pass
    return info


def git_commit(folder: str | os.PathLike = ".") -> str:
    """The short commit of the git checkout holding `folder`, "<commit> with uncommitted changes" when its tracked
    files differ from it, "unknown" outside a checkout (a result page names the code that produced it)."""
    try:
        run = lambda *args: subprocess.run(["git", *args], cwd=folder, capture_output=True, text=True)
        head = run("rev-parse", "--short", "HEAD")
        if head.returncode != 0:
            return "unknown"
        dirty = run("diff", "--quiet", "HEAD").returncode != 0
    except OSError:  # no git
        return "unknown"
    return head.stdout.strip() + (" with uncommitted changes" if dirty else "")


def package_versions() -> dict[str, Any]:
    """Python, the key packages' versions, the platform, the CPU count and the JAX backend of this run."""
    versions: dict[str, Any] = {"python": platform.python_version()}
    for name in VERSIONED_PACKAGES:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = None
    versions["platform"] = platform.platform()
    versions["cpu_count"] = os.cpu_count()
    versions["cpu"] = cpu_info()
    try:
        import jax

        versions["jax_backend"] = jax.default_backend()
        versions["devices"] = [str(device) for device in jax.devices()]
    except Exception as error:  # a broken accelerator setup must not stop a run from being recorded
        versions["jax_backend"] = f"unavailable: {error}"
    return versions
