"""Build the compiled inner loops: every ``aam/**/*_loops.pyx`` becomes an extension module.

The metadata lives in setup.cfg; this file only declares the extensions, so that
``pip install .`` (or ``-e .``) compiles the loops once, at install time, and the
first fit after installing runs at full speed (no just-in-time compilation).

Compiler flags (GCC and Clang):

- ``-O3`` and the reassociations numba's ``fastmath`` allowed before
  (``-fassociative-math -fno-signed-zeros -freciprocal-math -ffp-contract=fast``,
  so sums vectorise), but not ``-ffinite-math-only``: a diverging fit must
  still show itself by NaN and infinity;
- ``-fno-wrapv``: Python's own flags make signed overflow wrap, which
  keeps the compiler from vectorising loops indexed by signed integers
  (every memoryview loop);
- ``-march=native`` when the compiler takes it, as the loops are built on the
  machine that runs them, without vector gathers (:data:`NO_GATHER`, GCC); ``AAM_PORTABLE=1`` leaves it out (for wheels built
  to be copied elsewhere).
"""

import compileall
import os
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path

import numpy as np
from Cython.Build import cythonize
from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

#: GCC: no vector gathers (on several x86 CPUs, and under the GDS microcode
#: fix, a gather is slower than its scalar loads: warp_maps ran 4x slower).
NO_GATHER = "-mtune-ctrl=^use_gather_2parts,^use_gather_4parts,^use_gather"
FAST_MATH = ["-fassociative-math", "-fno-signed-zeros", "-freciprocal-math", "-ffp-contract=fast",
             "-fno-math-errno", "-fno-trapping-math"]


def accepts(flag):
    """Whether the C compiler builds a trivial file with `flag`."""
    compiler = (sysconfig.get_config_var("CC") or "cc").split()
    with tempfile.TemporaryDirectory() as folder:
        source = Path(folder) / "probe.c"
        source.write_text("int main(void) { return 0; }\n")
        try:
            done = subprocess.run(compiler + [flag, str(source), "-o", str(Path(folder) / "probe")],
                                  capture_output=True, timeout=60)
        except (OSError, subprocess.SubprocessError):
            return False
        return done.returncode == 0


def compile_flags():
    if sys.platform == "win32":
        return ["/O2", "/fp:fast"]
    flags = ["-O3", "-fno-wrapv"] + FAST_MATH
    if os.environ.get("AAM_PORTABLE", "") in ("", "0") and accepts("-march=native"):
        flags.append("-march=native")
        if accepts(NO_GATHER):
            flags.append(NO_GATHER)
    return flags


def extensions():
    flags = compile_flags()
    modules = []
    for source in sorted(Path("aam").rglob("*_loops.pyx")):
        name = ".".join(source.with_suffix("").parts)
        modules.append(Extension(name, [str(source)], include_dirs=[np.get_include()],
                                 extra_compile_args=flags,
                                 define_macros=[("NPY_NO_DEPRECATED_API", "NPY_1_7_API_VERSION")]))
    return cythonize(modules, language_level=3, nthreads=os.cpu_count() or 1,
                     compiler_directives={"boundscheck": False, "wraparound": False, "cdivision": True,
                                          "initializedcheck": False, "nonecheck": False,
                                          "embedsignature": True})


class BuildInPlace(build_ext):
    """build_ext, and for a build in place (``pip install -e .``) the package's bytecode too, as pip
    compiles a regular install's: Python then never compiles a module at import, even where
    ``PYTHONDONTWRITEBYTECODE`` keeps it from writing what it compiled (many containers set it; every
    ``aam`` command then spent 0.15-0.3 s compiling the package before its work)."""

    def run(self):
        super().run()
        if self.inplace:
            for folder in ("aam", os.path.join("tools", "annotate")):
                compileall.compile_dir(folder, quiet=1)


# the extensions compile in parallel, one per core
setup(ext_modules=extensions(), cmdclass={"build_ext": BuildInPlace},
      options={"build_ext": {"parallel": os.cpu_count() or 1}})
