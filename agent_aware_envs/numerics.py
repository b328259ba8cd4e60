"""What decides this machine's floating-point results, and the settings that make them the same on any x86-64 CPU.

torch, MKL, numpy and OpenBLAS each pick a code path by the CPU's instruction set (AVX2, AVX-512, ...), and
two paths round differently in the last bits: one episode of the controller then drifts apart (its rollouts
and contacts amplify the bits), and so may a data set's clouds. :data:`PINNED_PATHS` names, for each library
that lets one choose, a path every x86-64 CPU takes. :func:`pin_paths` sets them, unless the user set them
(or ``AAE_NUMERICS=native``, which keeps each library's own choice); importing :mod:`agent_aware_envs` calls
it first thing. torch and MKL read their setting at their first computation, numpy and OpenBLAS when numpy is
loaded: in a process that loaded numpy before this package (``import gymnasium`` first), numpy keeps the
machine's own paths, and :func:`numerics` says so. Processes this one starts (the leaderboard's and the
collection's workers) inherit the settings. Embree (Open3D's ray caster) and PhysX choose for themselves.

:func:`numerics` records what is in force: the CPU and the path each library takes, thread counts and versions.
Result files, dataset manifests and checkpoint cards carry it.
"""

from __future__ import annotations

import ctypes
import os
import platform
from dataclasses import asdict, dataclass
from importlib.metadata import PackageNotFoundError, version

NUMERICS_FORMAT = 1
"""The schema version of a :class:`Numerics` record."""

NUMPY_V2_FEATURES = ("SSSE3", "SSE41", "POPCNT", "SSE42")
"""The x86-64-v2 extensions, which every x86-64 CPU that runs numpy 2.4's baseline has: numpy 2.3 dispatches them
(its baseline is SSE3), numpy 2.4 builds its baseline with them."""
NUMPY_DISPATCH = {
    "2.3": ("AVX", "F16C", "FMA3", "AVX2", "AVX512F", "AVX512CD", "AVX512_KNL", "AVX512_KNM", "AVX512_SKX",
            "AVX512_CLX", "AVX512_CNL", "AVX512_ICL", "AVX512_SPR"),
    "2.4": ("X86_V3", "X86_V4", "AVX512_ICL", "AVX512_SPR"),
}
"""By numpy release, its dispatched x86 extensions beyond x86-64-v2, by the names it reads from
``NPY_DISABLE_CPU_FEATURES`` (2.4 groups them by level; a name it does not dispatch makes it warn at import).
With all of them off, either runs the same x86-64-v2 loops: this suite's part digests come out the same under numpy
2.3.5 and 2.4.6 so pinned."""


def _numpy_dispatch() -> tuple[str, ...]:
    """:data:`NUMPY_DISPATCH` of the installed numpy, read from its metadata (numpy is not imported)."""
    try:
        major, minor = (int(part) for part in version("numpy").split(".")[:2])
    except (PackageNotFoundError, ValueError):
        major, minor = 2, 4
    return NUMPY_DISPATCH["2.4" if (major, minor) >= (2, 4) else "2.3"]


PINNED_PATHS = {
    # torch's vectorized kernels (sums, transcendental functions): the build's baseline loops, not AVX2/AVX-512
    "ATEN_CPU_CAPABILITY": "default",
    # MKL, torch's BLAS: its conditional numerical reproducibility branch that gives the same results on every CPU
    "MKL_CBWR": "COMPATIBLE",
    # numpy: its x86-64-v2 loops only
    "NPY_DISABLE_CPU_FEATURES": " ".join(_numpy_dispatch()),
    # numpy's OpenBLAS: the SSE4.2 kernels, which every CPU that runs numpy's baseline runs
    "OPENBLAS_CORETYPE": "Nehalem",
}
"""The environment variables that choose each library's code path, and the values this package sets."""
NATIVE = "AAE_NUMERICS"
"""``AAE_NUMERICS=native``: leave every library on the path it picks for this CPU (faster, machine-specific)."""
PACKAGES = ("torch", "numpy", "sapien", "open3d", "mani-skill")
EMBREE_KERNELS = ("avx2", "avx", "sse2")
"""The instruction sets of the kernels Open3D's Embree is built with, best first: it runs the best this CPU has."""


def pin_paths() -> dict[str, str]:
    """Set each of :data:`PINNED_PATHS` that the environment does not set already; returns those set here.

    Nothing is set with ``AAE_NUMERICS=native``.
    """
    if os.environ.get(NATIVE) == "native":
        return {}
    chosen = {key: value for key, value in PINNED_PATHS.items() if key not in os.environ}
    os.environ.update(chosen)
    return chosen


@dataclass(frozen=True)
class Numerics:
    """What decides the floating-point results of this process.

    Attributes:
        format: :data:`NUMERICS_FORMAT`.
        cpu: the CPU's model name; cpu_flags: its instruction-set extensions that the libraries choose by.
        torch_capability: torch's CPU capability in force ("DEFAULT", "AVX2", "AVX512").
        mkl: MKL's version and its ``MKL_CBWR`` branch ("AUTO": chosen for this CPU) as the environment sets it
            (MKL reports no branch; it reads the variable at its first call).
        onednn: oneDNN's version and ``ONEDNN_MAX_CPU_ISA`` ("ALL": the best this CPU has).
        numpy_simd: numpy's dispatched extensions beyond x86-64-v2 in use (none: the x86-64-v2 loops only).
        openblas: the kernels numpy's OpenBLAS runs (its core type).
        embree: the kernels Open3D's Embree runs (Open3D does not report it: the best of :data:`EMBREE_KERNELS`
            that this CPU has).
        render_device: the render device SAPIEN finds ("cpu": one on the CPU, such as Mesa's lavapipe; "gpu";
            "none"): the robot camera's ``auto`` backend renders with it where there is one and ray-casts where
            there is none, and the two see slightly different clouds.
        threads: torch's intra- and inter-op threads, OpenBLAS's threads.
        versions: the numeric packages' versions (:data:`PACKAGES`) and the C library's.
        environment: the path-choosing variables as set (:data:`PINNED_PATHS`' keys, ``ONEDNN_MAX_CPU_ISA``).
        pinned: whether every library that lets one choose is on its :data:`PINNED_PATHS` path.
    """

    format: int
    cpu: str
    cpu_flags: tuple[str, ...]
    torch_capability: str
    mkl: str
    onednn: str
    numpy_simd: tuple[str, ...]
    openblas: str
    embree: str
    render_device: str
    threads: dict[str, int]
    versions: dict[str, str]
    environment: dict[str, str]
    pinned: bool

    def as_json(self) -> dict:
        """The record as JSON values."""
        return json_values(asdict(self))

    @classmethod
    def from_json(cls, record: dict) -> Numerics:
        """The record of :meth:`as_json`; another format is an error."""
        if record.get("format") != NUMERICS_FORMAT:
            raise ValueError(f"numerics format {record.get('format')!r}, this version reads {NUMERICS_FORMAT}")
        return cls(**{**record, "cpu_flags": tuple(record["cpu_flags"]), "numpy_simd": tuple(record["numpy_simd"])})

    def summary(self) -> str:
        """One line: the CPU and each library's path."""
        numpy = "+".join(self.numpy_simd) or "baseline"
        return (f"{self.cpu}; torch {self.torch_capability}, MKL {self.mkl}, numpy {numpy}, OpenBLAS {self.openblas}, "
                f"Embree {self.embree}, render device {self.render_device}; "
                f"{'pinned' if self.pinned else 'not pinned'} paths")


def json_values(value):
    """``value`` with tuples as lists (JSON's form)."""
    if isinstance(value, dict):
        return {k: json_values(v) for k, v in value.items()}
    if isinstance(value, tuple | list):
        return [json_values(v) for v in value]
    return value


CPU_FLAGS = ("sse4_2", "avx", "fma", "avx2", "avx512f", "avx512bw", "avx512vl", "avx512_vnni", "avx512_bf16",
             "amx_tile")
"""The extensions whose presence changes a library's path."""


def _cpuinfo() -> tuple[str, tuple[str, ...]]:
    """(model name, :data:`CPU_FLAGS` present) of the first processor in ``/proc/cpuinfo``."""
    fields = {}
    try:
        with open("/proc/cpuinfo") as info:
            for line in info:
                key, _, value = line.partition(":")
                fields.setdefault(key.strip(), value.strip())
    except OSError:
        pass
    flags = set(fields.get("flags", "").split())
    model = fields.get("model name", platform.processor() or platform.machine())
    if "cpu family" in fields:  # a hypervisor may show a bare "AMD EPYC": the family and model tell generations apart
        model += (f" (family {fields['cpu family']}, model {fields.get('model', '?')}, "
                  f"stepping {fields.get('stepping', '?')})")
    return model, tuple(f for f in CPU_FLAGS if f in flags)


def _openblas() -> tuple[str, int]:
    """(core type, threads) of the OpenBLAS this process loaded, ("absent", 0) if none."""
    try:
        with open("/proc/self/maps") as maps:
            paths = {line.split()[-1] for line in maps if "openblas" in line.rsplit("/", 1)[-1].lower()}
    except OSError:
        paths = set()
    for path in sorted(paths):
        library = ctypes.CDLL(path)
        for prefix, suffix in (("scipy_", "64_"), ("", "64_"), ("", "")):
            corename = getattr(library, f"{prefix}openblas_get_corename{suffix}", None)
            threads = getattr(library, f"{prefix}openblas_get_num_threads{suffix}", None)
            if corename is not None and threads is not None:
                corename.restype = ctypes.c_char_p
                return corename().decode(), int(threads())
    return "absent", 0


def _torch_builds() -> tuple[str, str]:
    """(MKL's version, oneDNN's version) in torch's build."""
    import torch

    mkl, onednn = "absent", "absent"
    for line in torch.__config__.show().splitlines():
        if "Math Kernel Library Version" in line:
            mkl = line.split("Version", 1)[1].split("-")[0].strip()
        elif "MKL-DNN" in line:
            onednn = line.split("MKL-DNN", 1)[1].split("(")[0].strip()
    return mkl, onednn


def package_versions(names) -> dict[str, str]:
    """Each installed distribution's version by name, "absent" where it is not installed."""
    found = {}
    for name in names:
        try:
            found[name] = version(name)
        except PackageNotFoundError:
            found[name] = "absent"
    return found


def numerics() -> Numerics:
    """The record of this process's numerics (imports torch, numpy and SAPIEN)."""
    import torch
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    from agent_aware_envs.tasks.articulated import default_render_backend

    cpu, flags = _cpuinfo()
    capability = torch.backends.cpu.get_cpu_capability()
    mkl, onednn = _torch_builds()
    simd = tuple(feature for feature in __cpu_dispatch__
                 if __cpu_features__.get(feature) and feature not in NUMPY_V2_FEATURES)
    openblas, blas_threads = _openblas()
    embree = next((isa for isa in EMBREE_KERNELS if isa == "sse2" or isa in flags), "sse2")
    keys = (*PINNED_PATHS, "ONEDNN_MAX_CPU_ISA", NATIVE)
    environment = {key: os.environ[key] for key in keys if key in os.environ}
    cbwr = os.environ.get("MKL_CBWR", "AUTO")
    pinned = (capability == "DEFAULT" and cbwr == PINNED_PATHS["MKL_CBWR"] and not simd
              and openblas.lower() in (PINNED_PATHS["OPENBLAS_CORETYPE"].lower(), "absent"))
    return Numerics(
        format=NUMERICS_FORMAT, cpu=cpu, cpu_flags=flags, torch_capability=capability, mkl=f"{mkl} ({cbwr})",
        onednn=f"{onednn} ({os.environ.get('ONEDNN_MAX_CPU_ISA', 'ALL')})", numpy_simd=simd, openblas=openblas,
        embree=embree, render_device=default_render_backend(),
        threads=dict(torch=torch.get_num_threads(), torch_interop=torch.get_num_interop_threads(),
                     openblas=blas_threads),
        versions={**package_versions(PACKAGES), "libc": " ".join(platform.libc_ver()) or "unknown"},
        environment=environment, pinned=pinned)

