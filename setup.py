"""Build of movingmass: pure Python (see pyproject.toml) plus the native MuJoCo engine plugin.

mjplugin/*.c is compiled into movingmass/libmovingmass_hydro.so against the headers and the
shared library of the pinned mujoco wheel, which pyproject.toml lists as a build requirement. The
extension is optional: without a C compiler (or without the wheel's library) the install still
succeeds, and `import movingmass` falls back to the Python callback backend and says so.
The library links libmujoco by its soname; at run time it resolves to the copy that
`import mujoco` has already loaded (the run path $ORIGIN/../mujoco finds the wheel's otherwise),
so the plugin registers in the same MuJoCo the bindings use.
"""

import glob
import importlib.util
import os
import sys

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext
from setuptools.command.build_py import build_py
from setuptools.errors import CompileError

PLUGIN = "movingmass.libmovingmass_hydro"
SOURCES = sorted(glob.glob(os.path.join("mjplugin", "*.c")))
HEADERS = sorted(glob.glob(os.path.join("mjplugin", "*.h")))


def _mujoco_dir():
    """The installed mujoco package's directory, found without importing it."""
    spec = importlib.util.find_spec("mujoco")
    if spec is None or not spec.submodule_search_locations:
        return None
    return list(spec.submodule_search_locations)[0]


class BuildPlugin(build_ext):
    """build_ext that gives the plugin a plain library name and MuJoCo's include/link flags."""

    def get_ext_filename(self, fullname):
        # distutils asks with the full dotted name in some places and the last part in others
        if fullname in (PLUGIN, PLUGIN.rsplit(".", 1)[-1]):
            suffix = ".dylib" if sys.platform == "darwin" else ".so"
            return os.path.join(*fullname.split(".")) + suffix
        return super().get_ext_filename(fullname)

    def build_extension(self, ext):
        if ext.name == PLUGIN:
            self._configure_plugin(ext)
        super().build_extension(ext)

    @staticmethod
    def _configure_plugin(ext):
        if sys.platform not in ("linux", "darwin"):
            raise CompileError(f"the MuJoCo plugin build supports Linux and macOS, not {sys.platform}")
        mj = _mujoco_dir()
        if mj is None:
            raise CompileError("mujoco is not installed in the build environment")
        include = os.path.join(mj, "include")
        pattern = "libmujoco*.dylib" if sys.platform == "darwin" else "libmujoco.so.*"
        libs = sorted(glob.glob(os.path.join(mj, pattern)))
        if not os.path.isfile(os.path.join(include, "mujoco", "mjplugin.h")) or not libs:
            raise CompileError(f"no MuJoCo headers/library in {mj}")
        origin = "@loader_path" if sys.platform == "darwin" else "$ORIGIN"
        ext.include_dirs.append(include)
        ext.extra_link_args += [libs[0], f"-Wl,-rpath,{origin}/../mujoco"]


# Data that the package reads at run time; a checkout reads it in place, a wheel carries a copy
# (movingmass/_paths.py looks for it there first).
DATA = {"models": "models", "scenarios": os.path.join("renders", "scenarios")}


class BuildPyWithData(build_py):
    """build_py that also copies the MJCF models and the render scenarios into the package."""

    def run(self):
        super().run()
        if self.editable_mode:  # an editable install reads the source tree
            return
        for name, src in DATA.items():
            for path in glob.glob(os.path.join(src, "**", "*"), recursive=True):
                if os.path.isfile(path) and path.endswith((".xml", ".json", ".md")):
                    dest = os.path.join(self.build_lib, "movingmass", "_data", name, os.path.relpath(path, src))
                    self.mkpath(os.path.dirname(dest))
                    self.copy_file(path, dest)


setup(
    ext_modules=[
        Extension(
            PLUGIN,
            sources=SOURCES,
            depends=HEADERS,
            extra_compile_args=["-std=c11", "-O2", "-fvisibility=hidden"],
            libraries=["m"],
            optional=True,
        )
    ],
    cmdclass={"build_ext": BuildPlugin, "build_py": BuildPyWithData},
)
