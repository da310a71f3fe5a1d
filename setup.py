"""Builds vsa_pin's compiled kernel ``vsa_pin._kernel`` (everything else is in pyproject.toml).

The kernel is optional: with no C++17 compiler, or with ``VSA_PIN_PURE_PYTHON=1`` set,
vsa_pin installs without it and runs in pure Python. It compiles against the Eigen
headers and Pinocchio's spatial headers that the ``libpinocchio`` wheel and its dependencies ship, and
links coal's library (the contact).

Its sources (``src/vsa_pin/cpp``) are the bindings, the contact, and one file per rigid-body
algorithm, written for the kernel's own tree of one-degree-of-freedom joints (no Pinocchio
joint type or algorithm is instantiated), compiled in parallel on every core (``VSA_PIN_BUILD_JOBS`` sets how
many at once): under a minute and under 1.5 GB per compiler on a 2-core machine (docs/benchmarks.md).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

DEFINES = [("NDEBUG", None)]


CPP = "src/vsa_pin/cpp"
ARCH = [] if os.environ.get("VSA_PIN_PORTABLE") else ["-march=native", "-ffp-contract=off"]
"""The kernel is built for this machine's CPU (about 12 % faster on the closed loop); set
VSA_PIN_PORTABLE=1 to build one that runs on any x86-64 (an image or wheel for other machines).
No fused multiply-adds, so the kernel rounds its scalar arithmetic as NumPy does."""
KERNEL_SOURCES = ("kernel", "contact", "aba", "jerk", "gravity", "frames", "energy", "model")
"""The translation units: the bindings, the contact on coal, and one file per rigid-body algorithm on the kernel's own
tree (plain Eigen, a few seconds each). They are compiled in this order (setuptools sorts them by name;
:class:`BuildKernel` restores it): on two cores the longest, the bindings, runs beside all the others."""
OWN_ABI = ("contact.cpp",)
"""Sources that call into a shared library (coal, from the ``coal`` wheel) by its C++ types: built for
the baseline CPU, as the library is, so that Eigen lays out the types it shares the same way."""


def pinocchio_include() -> Path:
    """The include folder of the cmeel prefix that holds Pinocchio's headers."""
    for entry in sys.path:
        inc = Path(entry) / "cmeel.prefix" / "include"
        if (inc / "pinocchio" / "spatial.hpp").is_file() and (inc / "eigen3").is_dir():
            return inc
    raise RuntimeError("Pinocchio's headers were not found (pip install libpinocchio cmeel-eigen)")


def _headers(path: Path, seen: set[Path] | None = None) -> set[Path]:
    """The kernel's own headers that ``path`` includes, directly or through another of them."""
    seen = set() if seen is None else seen
    for line in path.read_text().splitlines():
        if line.startswith('#include "'):
            header = (path.parent / line.split('"')[1]).resolve()  # as the compiler finds it: beside the includer
            if header.is_file() and header not in seen:
                seen.add(header)
                _headers(header, seen)
    return seen


def _stale(obj: str, src: str) -> bool:
    """Whether the object file ``obj`` of ``src`` is older than it or than a header it includes."""
    if not os.path.exists(obj):
        return True
    built = os.stat(obj).st_mtime
    return any(os.stat(p).st_mtime >= built for p in [Path(src), *_headers(Path(src))])


class BuildKernel(build_ext):
    """Finds the headers at build time; leaves the kernel out (with a message) if it cannot build it."""

    def build_extensions(self) -> None:
        if os.environ.get("VSA_PIN_PURE_PYTHON"):
            print("vsa_pin: VSA_PIN_PURE_PYTHON is set; installing without the compiled kernel")
            return
        try:
            import pybind11

            inc = pinocchio_include()
        except (ImportError, RuntimeError) as e:
            print(f"vsa_pin: installing without the compiled kernel: {e}")
            return
        from pybind11.setup_helpers import ParallelCompile

        # the sources at once, one per core (0: all); a rebuild compiles only the sources changed since (or whose headers did)
        ParallelCompile("VSA_PIN_BUILD_JOBS", needs_recompile=_stale).install()
        lib = inc.parent / "lib"
        for ext in self.extensions:
            ext.include_dirs += [pybind11.get_include(), str(inc), str(inc / "eigen3"), CPP]
            ext.library_dirs += [str(lib)]
            ext.libraries += ["coal"]  # contact detection (contact.cpp)
            # found next to the installed package, or where it was built against (an editable install)
            ext.runtime_library_dirs += ["$ORIGIN/../cmeel.prefix/lib", str(lib)]
        compile_one = self.compiler._compile

        def _compile(obj, src, ext, cc_args, extra_postargs, pp_opts):  # type: ignore[no-untyped-def]
            if src.endswith(OWN_ABI):
                extra_postargs = [a for a in extra_postargs if a not in ARCH]
            return compile_one(obj, src, ext, cc_args, extra_postargs, pp_opts)

        self.compiler._compile = _compile
        compile_all = self.compiler.compile
        rank = {os.path.normpath(f"{CPP}/{name}.cpp"): i for i, name in enumerate(KERNEL_SOURCES)}

        def compile_in_order(sources, *args, **kwargs):  # type: ignore[no-untyped-def]
            order = sorted(sources, key=lambda src: rank.get(os.path.normpath(src), len(rank)))
            objects = dict(zip(order, compile_all(order, *args, **kwargs)))
            return [objects[src] for src in sources]  # linked in setuptools' (sorted) order: the same library

        self.compiler.compile = compile_in_order
        super().build_extensions()


setup(
    ext_modules=[
        Extension(
            "vsa_pin._kernel",
            [f"{CPP}/{name}.cpp" for name in KERNEL_SOURCES],
            depends=sorted(str(p) for p in Path(CPP).glob("*.hpp")),  # a changed header rebuilds (the sources that include it)
            language="c++",
            define_macros=DEFINES,
            extra_compile_args=["-std=c++17", "-O3", "-g0", "-fvisibility=hidden", "-w", *ARCH],
            optional=True,  # a failed compile leaves pure Python
        )
    ],
    cmdclass={"build_ext": BuildKernel},
)
