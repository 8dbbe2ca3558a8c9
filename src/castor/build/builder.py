"""Build the castor FMUs: Castor.fmu (pythonfmu), CastorNative.fmu (self-contained C), Chassis.fmu, Vehicle.fmu
and VehicleNative.fmu (Vehicle.fmu's vehicle in C, self-contained as CastorNative.fmu).

Both castor FMUs run the same compiled co-simulation component (castor.native.csrc),
declare the same model description (`castor.build.model_description.castor_model_description`)
and differ only in the layer that meets the host:

- **Castor.fmu**: pythonfmu's export layer (upstream + patches, ``pythonfmu_export/``) runs a slave script
  in the host's Python; the slave maps every call onto the component, which the FMU carries as
  a compiled library in a bundle package of its own name (``castor_fmu_<hash>``: two different
  builds in one process never share code). Needs a Python 3 with no packages in the host.
- **CastorNative.fmu**: the component with its FMI 2.0 layer (castor_fmi2.c) compiled for
  linux64 and, with mingw-w64, win64 (runtime linked statically), plus ``sources/`` for any
  other platform. Needs nothing but the FMU.

The pythonfmu FMUs (Castor, Chassis, Vehicle) share one recipe (`PythonFmu`,
`_build_pythonfmu`): each gives its members, the recipe adds the patched export layer and the GUID.

Every FMU carries ``documentation/index.html`` (`castor.build.documentation`), written from its model
description and a brief of its model (`_with_documentation`).

Builds are reproducible (sorted members with fixed dates and modes, a GUID derived from the
content, the generation date from ``$SOURCE_DATE_EPOCH`` or left out) and atomic (a unique
temporary file renamed onto the destination). Every FMU carries its GUID, and its binaries
refuse an instantiation with another one.
"""

from __future__ import annotations

import datetime
import hashlib
import importlib.resources
import os
import pathlib
import platform
import re
import shutil
import sys
import tempfile
import uuid
import warnings
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

from castor.io.csv_files import OutputError
from castor.spec.defaults import (DEFAULT_CHASSIS_PATH, DEFAULT_FMU_PATH, DEFAULT_NATIVE3_PATH, DEFAULT_NATIVE_PATH,
                                  DEFAULT_VEHICLE_NATIVE_PATH, DEFAULT_VEHICLE_PATH)

from .documentation import CASTOR_BRIEF, CHASSIS_BRIEF, DOCUMENTATION_PATH, VEHICLE_BRIEF, ModelBrief, fmu_documentation

__all__ = ["build_fmu", "build_native_fmu", "build_chassis_fmu", "build_vehicle_fmu", "SLAVE_SCRIPT", "CHASSIS_SCRIPT",
           "slave_script", "NativePlatformWarning", "package_version", "build_native_fmu3", "build_vehicle_native_fmu",
           "vehicle_native_model_description"]

SLAVE_SCRIPT = "castor_fmu_slave.py"
CHASSIS_SCRIPT = "castor_chassis_slave.py"
NATIVE_IDENTIFIER = "CastorNative"
ZIP_DATE = (1980, 1, 1, 0, 0, 0)         # the earliest date a zip member can carry
# Members are stored, not deflated, as pythonfmu writes them: a master such as fmpy's simulate_fmu
# extracts the archive at every run, and inflating took 4x as long as copying.
ZIP_COMPRESSION = zipfile.ZIP_STORED
GUID_PLACEHOLDER = "{00000000-0000-0000-0000-000000000000}"
GUID_FILE = "resources/castor_guid.txt"   # read by the patched export layer at fmi2Instantiate
GUID_HEADER = "castor_guid.h"             # the native FMU's GUID, compiled into its binaries
NATIVE_CFLAGS = ("-std=c99", "-O2", "-shared", "-fvisibility=hidden")
MINGW = "x86_64-w64-mingw32-gcc"


class NativePlatformWarning(UserWarning):
    """A platform's binary was left out of CastorNative.fmu (its compiler is missing)."""


def package_version() -> str:
    """castor-shimmy's version (one source: the package metadata)."""
    from castor.version import __version__
    return __version__


SLAVE_VERSION_LINE = 'VERSION = "0+unknown"'


def _copy_slave(name: str, dest: pathlib.Path) -> None:
    """The slave script ``name`` at ``dest`` with the package's version written in (the FMU's
    modelDescription version and the slave's own are castor-shimmy's: one version)."""
    text = slave_script(name).read_text()
    if text.count(SLAVE_VERSION_LINE) != 1:
        raise RuntimeError(f"slave script {name} has no single line {SLAVE_VERSION_LINE!r} to set its version")
    dest.write_text(text.replace(SLAVE_VERSION_LINE, f"VERSION = {package_version()!r}", 1))


def slave_script(name: str) -> pathlib.Path:
    """Path of a slave script of ``castor.build.slave_sources`` (the top-level ``fmu_src/`` of the
    source tree, shipped inside the wheel)."""
    resource = importlib.resources.files("castor.build.slave_sources") / name
    path = pathlib.Path(str(resource))
    if not path.is_file():
        raise FileNotFoundError(f"slave script {name} not found in castor.build.slave_sources ({path}): "
                                "the installation is incomplete; reinstall castor-shimmy")
    return path


# ------------------------------------------------------------------ common pieces

def _check_dest(dest: str | pathlib.Path) -> pathlib.Path:
    dest = pathlib.Path(dest).resolve()
    if dest.suffix != ".fmu":
        raise ValueError(f"FMU path {str(dest)!r} is invalid: allowed a file name ending in .fmu")
    dest.parent.mkdir(parents=True, exist_ok=True)
    return dest


def _generation_date() -> str | None:
    """ISO date of ``$SOURCE_DATE_EPOCH`` (the reproducible-builds convention), or None."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    if not epoch:
        return None
    try:
        moment = datetime.datetime.fromtimestamp(int(epoch), tz=datetime.timezone.utc)
    except (ValueError, OverflowError, OSError):
        raise ValueError(f"SOURCE_DATE_EPOCH = {epoch!r} is invalid: allowed whole seconds since 1970") from None
    return moment.isoformat(timespec="seconds").replace("+00:00", "Z")


def _content_guid(members: dict[str, bytes]) -> str:
    """A GUID that is a function of the members' names and bytes (reproducible builds)."""
    digest = hashlib.sha256()
    for name in sorted(members):
        digest.update(name.encode() + b"\0" + hashlib.sha256(members[name]).digest())
    return "{" + str(uuid.UUID(bytes=digest.digest()[:16], version=5)) + "}"


def _write_zip(dest: pathlib.Path, members: dict[str, bytes]) -> pathlib.Path:
    """The members as a reproducible archive at ``dest``, written to a unique temporary file in the
    same folder and renamed onto it (concurrent builds and readers never see a partial file). When
    the write fails (a full disk, a file size limit, no permission) the temporary file is removed,
    a previous ``dest`` is left as it was, and OutputError says why in one line."""
    try:
        fd, tmp_name = tempfile.mkstemp(dir=dest.parent, prefix=f".{dest.name}.", suffix=".part")
    except OSError as exc:
        raise OutputError(f"{dest} cannot be written: {exc.strerror or exc}") from None
    os.close(fd)
    tmp = pathlib.Path(tmp_name)
    try:
        with zipfile.ZipFile(tmp, "w", ZIP_COMPRESSION) as out:
            for name in sorted(members):
                info = zipfile.ZipInfo(name, date_time=ZIP_DATE)
                info.compress_type = ZIP_COMPRESSION
                info.external_attr = (0o100755 if name.startswith("binaries/") else 0o100644) << 16
                info.create_system = 3     # unix, whatever the build host
                out.writestr(info, members[name])
        os.chmod(tmp, 0o644)
        os.replace(tmp, dest)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"{dest} could not be written: {exc.strerror or exc}") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return dest


def _castor_structure() -> dict:
    """The castor FMUs' output dependencies, measured on the component (castor.build.dependencies)."""
    from castor.spec.variables import IMPULSE_OUTPUTS
    from .dependencies import direct_feedthrough, initial_dependencies
    outputs, initial = direct_feedthrough(), initial_dependencies()
    for var in IMPULSE_OUTPUTS:   # step-level: reported after doStep, 0 at the start
        outputs[var.name], initial[var.name] = [], []
    return {"outputs": outputs, "initial": initial}


def _native_structure() -> dict:
    """CastorNative.fmu's: the castor FMUs' with Model Exchange's (castor.build.dependencies): each output
    lists the continuous states and the inputs it depends on in either interface, each derivative its own."""
    from .dependencies import continuous_dependencies
    structure = _castor_structure()
    structure["continuous"] = continuous_dependencies()
    return structure


def _model_description(identifier: str, needs_tool: bool, structure: dict, source_files: tuple[str, ...] = (),
                       derivatives: bool = False, model_exchange: bool = False) -> bytes:
    from .model_description import castor_model_description
    import pythonfmu
    tool = f"castor-shimmy {package_version()}" + (f" with PythonFMU {pythonfmu.__version__}" if needs_tool else "")
    return castor_model_description(identifier, GUID_PLACEHOLDER, needs_tool, structure, package_version(),
                                    source_files, tool, _generation_date(), derivatives,
                                    model_exchange).encode("utf-8")


def _with_documentation(members: dict[str, bytes], brief: ModelBrief, platforms: Sequence[str]) -> dict[str, bytes]:
    """The members with ``documentation/index.html`` (`castor.build.documentation.fmu_documentation`) written
    from their model description (its GUID still the placeholder: the page is part of the hashed content)
    and ``brief``, for an FMU with binaries for ``platforms``."""
    return {**members, DOCUMENTATION_PATH: fmu_documentation(members["modelDescription.xml"], brief, platforms)}


def _with_guid(members: dict[str, bytes], extra: Callable[[str], dict[str, bytes]]) -> dict[str, bytes]:
    """The members with the content GUID in the model description, plus ``extra(guid)`` (the members
    that carry the GUID themselves and so are not part of its hash)."""
    guid = _content_guid(members)
    members = dict(members)
    members["modelDescription.xml"] = members["modelDescription.xml"].replace(GUID_PLACEHOLDER.encode(),
                                                                              guid.encode(), 1)
    members.update(extra(guid))
    return members


# ------------------------------------------------------------------ the pythonfmu FMUs

@dataclass(frozen=True)
class PythonFmu:
    """What one pythonfmu FMU (Castor.fmu, Chassis.fmu, Vehicle.fmu) adds to the recipe they share
    (`_build_pythonfmu`)."""

    identifier: str                             # the model identifier: binaries/<platform>/<identifier>.so
    members: Callable[[], dict[str, bytes]]     # every member but the export layer's binary and the GUID file
    platform_hint: str = ""                     # what to do instead on a platform that builds no export layer
    brief: ModelBrief = field(kw_only=True)     # the prose of its documentation/index.html


def _build_pythonfmu(fmu: PythonFmu, dest: str | pathlib.Path) -> pathlib.Path:
    """The recipe of every pythonfmu FMU: its members, pythonfmu's export layer compiled from the patched
    sources in ``binaries/linux64`` (the stock binaries are never shipped), the content GUID in the
    model description and in ``resources/castor_guid.txt`` (the patched layer compares them at
    fmi2Instantiate), written reproducibly and atomically at ``dest``."""
    from .export_layer import export_layer_bytes, platform_folder
    dest = _check_dest(dest)
    folder = platform_folder()
    if folder is None:
        raise RuntimeError(f"{fmu.identifier}.fmu is built on linux64 only (its export layer is compiled here), "
                           f"not on {platform.system()} {platform.machine()}{fmu.platform_hint}")
    members = fmu.members()
    members[f"binaries/{folder}/{fmu.identifier}.so"] = export_layer_bytes()
    members = _with_documentation(members, fmu.brief, [folder])
    return _write_zip(dest, _with_guid(members, lambda guid: {GUID_FILE: guid.encode()}))


def _pythonfmu_builder_members(script: str, structure: dict, table: dict,
                               project_files: dict[str, pathlib.Path] | None = None, **options: Any
                               ) -> dict[str, bytes]:
    """The members pythonfmu's own builder writes for a slave script of ``castor.build.slave_sources``
    (with the package's version written in, the ``project_files`` beside it under their names, its
    ``options`` such as canGetAndSetFMUstate), less its stock binaries, the model description given
    the ``structure`` (ModelStructure), the units and ranges of ``table`` and a reproducible header."""
    from pythonfmu.builder import FmuBuilder
    from .model_description import postprocess_model_description
    with tempfile.TemporaryDirectory(prefix="castor_fmu_") as tmp:
        copy = pathlib.Path(tmp) / script
        _copy_slave(script, copy)
        project = pathlib.Path(tmp) / "project"
        project.mkdir()
        for name, source in (project_files or {}).items():
            shutil.copyfile(source, project / name)
        raw = pathlib.Path(tmp) / "raw.fmu"
        FmuBuilder.build_FMU(copy, dest=raw, project_files=sorted(project.iterdir()), **options)
        members: dict[str, bytes] = {}
        with zipfile.ZipFile(raw) as src:
            for item in src.infolist():
                if item.is_dir() or item.filename.startswith("binaries/"):
                    continue            # pythonfmu's stock binaries: replaced by the patched layer
                data = src.read(item.filename)
                if item.filename == "modelDescription.xml":
                    text = postprocess_model_description(data.decode("utf-8"), structure, table)
                    data = _normalize_header(text).encode("utf-8")
                members[item.filename] = data
    return _per_build_names(members, [script, *(project_files or {})])


def _per_build_names(members: dict[str, bytes], sources: list[str]) -> dict[str, bytes]:
    """The members with the slave script's and its project modules' (``sources``, file names under
    resources/) module names made per build, ``NAME_<16 hex digits>``: a hash of every resource, as
    Castor.fmu's bundle is named. pythonfmu's layer imports the slave into the interpreter of the
    process, whose ``sys.modules`` all FMUs share: two builds under one name would find each other's
    modules. slavemodule.txt names the renamed script; imports of the renamed modules follow."""
    stems = [pathlib.Path(name).stem for name in sources if name.endswith(".py")]
    digest = hashlib.sha256()
    for name in sorted(members):
        if name.startswith("resources/") and name != "resources/slavemodule.txt":
            digest.update(name.encode() + hashlib.sha256(members[name]).digest())
    renamed = {stem: f"{stem}_{digest.hexdigest()[:16]}" for stem in stems}
    pattern = re.compile(r"^(\s*(?:import|from)\s+)(" + "|".join(map(re.escape, stems)) + r")\b", re.M)
    out: dict[str, bytes] = {}
    for name, data in members.items():
        stem = pathlib.Path(name).stem
        if name == f"resources/{stem}.py" and stem in renamed:
            text = pattern.sub(lambda m: m.group(1) + renamed[m.group(2)], data.decode("utf-8"))
            out[f"resources/{renamed[stem]}.py"] = text.encode("utf-8")
        else:
            out[name] = data
    if members.get("resources/slavemodule.txt", b"").decode().strip() != stems[0]:
        raise RuntimeError(f"pythonfmu's slavemodule.txt does not name {sources[0]}")
    out["resources/slavemodule.txt"] = renamed[stems[0]].encode()
    return out


def _slave_module(script: str, modules: dict[str, ModuleType] | None = None) -> ModuleType:
    """A slave script of ``castor.build.slave_sources`` imported as a module of its own (to read its
    tables), with ``modules`` importable under the names its FMU gives them."""
    import importlib.util
    for name, module in (modules or {}).items():
        sys.modules.setdefault(name, module)
    path = slave_script(script)
    spec = importlib.util.spec_from_file_location(f"{path.stem}_table", path)
    if spec is None or spec.loader is None:
        raise ImportError(f"{path} cannot be imported")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# ------------------------------------------------------------------ Castor.fmu (pythonfmu)

def _bundle(version: str) -> tuple[str, dict[str, bytes]]:
    """The bundle package (catalogue, binding, compiled library) under a name that is a hash of its
    content, and the slave script that imports it: (module name of the slave, resources members).

    The bundle keeps castor's package layout for the modules it carries (``spec/variables.py``,
    ``spec/schema.py``, ``spec/continuous.py``, ``native/component.py``), so that their relative imports hold
    in both."""
    from castor.native import component as component_module
    from castor.native.library import LIBRARY_NAME, abi_version, library_bytes
    from castor.spec import continuous as continuous_module, schema as schema_module, variables as variables_module
    from .model_description import MODEL_DESCRIPTION
    _, library = library_bytes()
    files = {}
    for module in (variables_module, schema_module, continuous_module, component_module):
        path = pathlib.Path(str(module.__file__))
        files[f"{module.__name__.split('.')[1]}/{path.name}"] = path.read_bytes()
    files.update({"spec/__init__.py": b"", "native/__init__.py": b"", LIBRARY_NAME: library})
    script = slave_script(SLAVE_SCRIPT).read_text()
    digest = hashlib.sha256(script.encode() + version.encode())
    for name in sorted(files):
        digest.update(name.encode() + hashlib.sha256(files[name]).digest())
    bundle = f"castor_fmu_{digest.hexdigest()[:16]}"
    files["__init__.py"] = (
        f'"""Castor.fmu\'s bundle (castor-shimmy {version}, generated by castor.build.builder): the variable\n'
        'catalogue, the binding of the co-simulation component, and the compiled library."""\n\n'
        "import pathlib\n\nfrom .native import component\nfrom .spec import variables  # noqa: F401\n\n"
        f"VERSION = {version!r}\nDESCRIPTION = {MODEL_DESCRIPTION!r}\nABI_VERSION = {abi_version()}\n"
        f"LIBRARY = pathlib.Path(__file__).resolve().with_name({LIBRARY_NAME!r})\n_library = None\n\n\n"
        "def library() -> component.ComponentLibrary:\n"
        '    """The bundled library, loaded once and checked against this bundle\'s ABI version."""\n'
        "    global _library\n    if _library is None:\n"
        "        _library = component.ComponentLibrary(LIBRARY, ABI_VERSION)\n    return _library\n").encode()
    slave = script.replace('BUNDLE = "castor_fmu_bundle"', f"BUNDLE = {bundle!r}", 1)
    if slave == script:
        raise RuntimeError(f"{SLAVE_SCRIPT} has no BUNDLE line to fill in")
    members = {f"resources/{bundle}/{name}": data for name, data in files.items()}
    members[f"resources/{bundle}_slave.py"] = slave.encode()
    members["resources/slavemodule.txt"] = f"{bundle}_slave".encode()
    return bundle, members


def _pythonfmu_package() -> dict[str, bytes]:
    """pythonfmu's own package as its builder embeds it in every FMU (the slave imports it)."""
    import pythonfmu
    here = pathlib.Path(pythonfmu.__file__).resolve().parent
    return {f"resources/pythonfmu/{path.name}": path.read_bytes() for path in sorted(here.glob("*.py"))}


def build_fmu(dest: str | pathlib.Path = DEFAULT_FMU_PATH) -> pathlib.Path:
    """Build Castor.fmu at ``dest`` (a .fmu path) and return its path.

    The FMU holds pythonfmu's export layer compiled from the patched sources (``binaries/linux64``;
    CompileError when no C++ compiler or no Python headers exist: the stock binary crashes hosts and
    is never shipped), the slave script and the bundle with the compiled component, and the model
    description of `castor.build.model_description.castor_model_description`.
    """
    def members() -> dict[str, bytes]:
        _, members = _bundle(package_version())
        members.update(_pythonfmu_package())
        members["modelDescription.xml"] = _model_description("Castor", True, _castor_structure())
        return members

    return _build_pythonfmu(PythonFmu("Castor", members, "; build CastorNative.fmu with 'castor build --native' "
                                                         "or use its sources/", brief=CASTOR_BRIEF), dest)


# ------------------------------------------------------------------ CastorNative.fmu

def _native_sources() -> dict[str, bytes]:
    from castor.native.library import CSRC, FMI_HEADERS, FMI_SOURCES, HEADERS, SOURCES
    return {f"sources/{name}": (CSRC / name).read_bytes()
            for name in (*SOURCES, *FMI_SOURCES, *HEADERS, *FMI_HEADERS)}


def _compile_native(sources: dict[str, bytes], compiler: list[str], target: str, flags: tuple[str, ...],
                    glue: tuple[str, ...] | None = None, identifier: str = NATIVE_IDENTIFIER) -> bytes:
    """The FMU binary compiled from the sources (with their GUID header) by ``compiler``, cached: the
    component and an FMI ``glue`` (default the FMI 2.0 one), for the model ``identifier``."""
    from castor.native.toolchain import cached_build, run_compiler
    from castor.native.library import FMI_SOURCES, SOURCES
    c_files = [*SOURCES, *(FMI_SOURCES if glue is None else glue)]

    def build(out: pathlib.Path) -> None:
        with tempfile.TemporaryDirectory(prefix="castor_native_") as tmp:
            for name, data in sources.items():
                (pathlib.Path(tmp) / name.rsplit("/", 1)[-1]).write_bytes(data)
            run_compiler([*compiler, *NATIVE_CFLAGS, *flags, *c_files, "-lm"], out, pathlib.Path(tmp),
                         f"{identifier}.fmu for {target}", timeout=300)

    key: list[bytes | str] = [target, " ".join(compiler + list(NATIVE_CFLAGS + flags)), *c_files,
                              *[sources[k] for k in sorted(sources)]]
    _, data = cached_build(f"{identifier}-{target}.bin", key, build)
    return data


def native_targets() -> dict[str, tuple[list[str], tuple[str, ...], str]]:
    """The platforms this machine builds CastorNative.fmu for: folder -> (compiler, flags, file name)."""
    from castor.native.toolchain import find_compiler
    targets: dict[str, tuple[list[str], tuple[str, ...], str]] = {}
    if sys.platform.startswith("linux") and platform.machine() in ("x86_64", "AMD64"):
        targets["linux64"] = ([find_compiler("c")], ("-fPIC",), f"{NATIVE_IDENTIFIER}.so")
    mingw = shutil.which(MINGW)
    if mingw:
        # the C runtime and libgcc linked statically: the DLL needs only Windows' own DLLs; no time
        # stamp in its header and a fixed preferred base (ld's automatic one hashes the output path,
        # a temporary one), so that it rebuilds byte for byte
        targets["win64"] = ([mingw], ("-static", "-static-libgcc", "-Wl,--no-insert-timestamp",
                                      "-Wl,--disable-auto-image-base"), f"{NATIVE_IDENTIFIER}.dll")
    return targets


def build_native_fmu(dest: str | pathlib.Path = DEFAULT_NATIVE_PATH) -> pathlib.Path:
    """Build CastorNative.fmu at ``dest``: binaries for linux64 and, with mingw-w64 installed
    (``gcc-mingw-w64-x86-64``), win64, and ``sources/`` with every C file it needs (listed in
    ``<SourceFiles>``), so that a host on another platform compiles them. No Python in its binaries:
    ``needsExecutionTool="false"``. A missing platform compiler leaves that platform out, with a
    NativePlatformWarning."""
    from castor.native.library import FMI_SOURCES, SOURCES
    dest = _check_dest(dest)
    sources = _native_sources()
    members = dict(sources)
    members["modelDescription.xml"] = _model_description(NATIVE_IDENTIFIER, False, _native_structure(),
                                                         (*SOURCES, *FMI_SOURCES), derivatives=True,
                                                         model_exchange=True)
    targets = native_targets()
    if "win64" not in targets:
        warnings.warn(f"CastorNative.fmu is built without binaries/win64: {MINGW} is not installed "
                      "(Debian: apt-get install gcc-mingw-w64-x86-64)", NativePlatformWarning, stacklevel=2)

    def with_guid(guid: str) -> dict[str, bytes]:
        header = f"/* the GUID and model identifier of this build of CastorNative.fmu (castor.build.builder) */\n" \
                 f'#define CASTOR_GUID "{guid}"\n#define CASTOR_MODEL_IDENTIFIER "{NATIVE_IDENTIFIER}"\n'.encode()
        compiled = {**sources, f"sources/{GUID_HEADER}": header}
        extra = {f"sources/{GUID_HEADER}": header}
        for folder, (compiler, flags, name) in targets.items():
            extra[f"binaries/{folder}/{name}"] = _compile_native(compiled, compiler, folder, flags)
        return extra

    members = _with_documentation(members, CASTOR_BRIEF, sorted(targets))
    return _write_zip(dest, _with_guid(members, with_guid))


# ------------------------------------------------------------------ CastorNative3.fmu (FMI 3.0)

NATIVE3_IDENTIFIER = "CastorNative3"

# FMI 2.0's platform folders (native_targets) as FMI 3.0 names them
FMI3_PLATFORMS = {"linux64": "x86_64-linux", "win64": "x86_64-windows"}


def build_native_fmu3(dest: str | pathlib.Path = DEFAULT_NATIVE3_PATH) -> pathlib.Path:
    """Build CastorNative3.fmu at ``dest``: the FMI 3.0 FMU (Model Exchange and co-simulation) of the same
    component, through its FMI 3.0 glue (castor_fmi3.c), with the FMI 2.0 FMU's variables, value references,
    units, ranges and start values (`castor.build.model_description_fmi3`). Binaries for ``x86_64-linux`` and, with
    mingw-w64, ``x86_64-windows`` (the toolchain of `native_targets`), and ``sources/`` with its
    ``buildDescription.xml``; reproducible like CastorNative.fmu. A missing platform compiler leaves
    that platform out, with a NativePlatformWarning."""
    from castor.native.library import CSRC, FMI3_HEADERS, FMI3_SOURCES, HEADERS, SOURCES
    from .model_description_fmi3 import (EVENT_INDICATOR_REFERENCES, TIME_VALUE_REFERENCE, castor_build_description,
                                         castor_model_description_fmi3)
    dest = _check_dest(dest)
    sources = {f"sources/{name}": (CSRC / name).read_bytes() for name in (*SOURCES, *FMI3_SOURCES, *HEADERS,
                                                                         *FMI3_HEADERS)}
    sources["sources/buildDescription.xml"] = castor_build_description(
        NATIVE3_IDENTIFIER, (*SOURCES, *FMI3_SOURCES)).encode("utf-8")
    members = dict(sources)
    members["modelDescription.xml"] = castor_model_description_fmi3(
        NATIVE3_IDENTIFIER, GUID_PLACEHOLDER, _native_structure(), package_version(),
        f"castor-shimmy {package_version()}", _generation_date()).encode("utf-8")
    targets = native_targets()
    if "win64" not in targets:
        warnings.warn(f"CastorNative3.fmu is built without binaries/x86_64-windows: {MINGW} is not installed "
                      "(Debian: apt-get install gcc-mingw-w64-x86-64)", NativePlatformWarning, stacklevel=2)

    def with_guid(guid: str) -> dict[str, bytes]:
        header = (f"/* the instantiation token, model identifier and value reference of 'time' of this build of "
                  f"CastorNative3.fmu (castor.build.builder) */\n#define CASTOR_GUID \"{guid}\"\n"
                  f"#define CASTOR_MODEL_IDENTIFIER \"{NATIVE3_IDENTIFIER}\"\n"
                  f"#define CASTOR_VR_TIME {TIME_VALUE_REFERENCE}u\n"
                  f"#define CASTOR_VR_FIRST_INDICATOR {EVENT_INDICATOR_REFERENCES[0]}u\n").encode()
        compiled = {**sources, f"sources/{GUID_HEADER}": header}
        extra = {f"sources/{GUID_HEADER}": header}
        for folder, (compiler, flags, name) in targets.items():
            extra[f"binaries/{FMI3_PLATFORMS[folder]}/{NATIVE3_IDENTIFIER}{pathlib.Path(name).suffix}"] = \
                _compile_native(compiled, compiler, FMI3_PLATFORMS[folder], flags, FMI3_SOURCES, NATIVE3_IDENTIFIER)
        return extra

    members = _with_documentation(members, CASTOR_BRIEF, sorted(FMI3_PLATFORMS[folder] for folder in targets))
    return _write_zip(dest, _with_guid(members, with_guid))


# ------------------------------------------------------------------ Chassis.fmu

# Chassis.fmu's dependencies follow from its equations: y and vy are states, v is the
# parameter v_forward, ay = (F - k y - c vy) / m feeds the force input through.
CHASSIS_OUTPUT_DEPENDENCIES = {"y": [], "vy": [], "ay": ["F"], "v": []}
CHASSIS_INITIAL_DEPENDENCIES = {"y": ["y_0"], "vy": ["vy_0"], "v": ["v_forward"],
                                "ay": ["m_chassis", "k_lateral", "c_lateral", "y_0", "vy_0", "F"]}


def _normalize_header(xml_text: str) -> str:
    """The XML with a placeholder GUID and the generation date fixed or removed."""
    xml_text = re.sub(r'guid="[^"]*"', f'guid="{GUID_PLACEHOLDER}"', xml_text, count=1)
    date = _generation_date()
    replacement = f' generationDateAndTime="{date}"' if date else ""
    return re.sub(r'\s+generationDateAndTime="[^"]*"', replacement, xml_text, count=1)


def build_chassis_fmu(dest: str | pathlib.Path = DEFAULT_CHASSIS_PATH) -> pathlib.Path:
    """Build Chassis.fmu (a lateral chassis for co-simulation with Castor.fmu, pythonfmu) at ``dest``,
    with the patched export layer in ``binaries/linux64`` (the stock binaries are not shipped)."""
    structure = {"outputs": CHASSIS_OUTPUT_DEPENDENCIES, "initial": CHASSIS_INITIAL_DEPENDENCIES}
    return _build_pythonfmu(PythonFmu("Chassis", lambda: _pythonfmu_builder_members(
        CHASSIS_SCRIPT, structure, _slave_module(CHASSIS_SCRIPT).VARIABLE_TABLE), brief=CHASSIS_BRIEF), dest)


# ------------------------------------------------------------------ Vehicle.fmu

VEHICLE_SCRIPT = "castor_vehicle_slave.py"
VEHICLE_EQUATIONS = "castor_vehicle_equations.py"     # castor/vehicle.py, as Vehicle.fmu carries it


def _vehicle_module() -> ModuleType:
    """Vehicle.fmu's slave script as a module, its equations (castor.vehicle) under the name it imports."""
    from castor import vehicle
    return _slave_module(VEHICLE_SCRIPT, {pathlib.Path(VEHICLE_EQUATIONS).stem: vehicle})


def vehicle_structure() -> dict:
    """Vehicle.fmu's ModelStructure, from its equations (castor.vehicle): the states and the mounts'
    positions and velocities depend on no input; the accelerations (rd, ax_k, ay_k) on the yaw moment,
    the thrust and the castors' wrenches (direct feedthrough, the algebraic loop with the castors);
    initially every output depends on the parameters, and the accelerations on those inputs too."""
    module = _vehicle_module()
    direct = ["M_brake", "F_thrust"] + [f"{n}_{k}" for k in (1, 2) for n in ("Fx", "Fy", "Mz")]
    accelerating = {"rd", *(f"{n}_{k}" for k in (1, 2) for n in ("ax", "ay"))}
    parameters = list(module.PARAMETERS)
    outputs = {name: (direct if name in accelerating else []) for name in module.OUTPUTS}
    initial = {name: parameters + (direct if name in accelerating else []) for name in module.OUTPUTS}
    return {"outputs": outputs, "initial": initial}


def build_vehicle_fmu(dest: str | pathlib.Path = DEFAULT_VEHICLE_PATH) -> pathlib.Path:
    """Build Vehicle.fmu (a planar vehicle carrying one or two Castor.fmu, pythonfmu; docs/cosimulation.md)
    at ``dest``, with its equations (castor/vehicle.py) and the patched export layer in ``binaries/linux64``.
    It can get, set and serialize its FMU state (a master retakes steps with it)."""
    return _build_pythonfmu(PythonFmu("Vehicle", _vehicle_members, brief=VEHICLE_BRIEF), dest)


# ------------------------------------------------------------------ VehicleNative.fmu

VEHICLE_NATIVE_IDENTIFIER = "VehicleNative"
# the vehicle's component (castor.native.csrc: its model, saved state and generated layout, castor's libm)
# and its FMI 2.0 glue
VEHICLE_NATIVE_SOURCES = ("vehicle_model.c", "vehicle_component.c", "vehicle_state.c", "vehicle_layout.c",
                          "castor_libm.c", "vehicle_fmi2.c")
VEHICLE_NATIVE_HEADERS = ("vehicle_model.h", "vehicle_component.h", "vehicle_layout.h", "castor_libm.h")


def _vehicle_members() -> dict[str, bytes]:
    """Vehicle.fmu's members as pythonfmu's builder writes them (less the export layer and the GUID)."""
    from castor import vehicle
    return _pythonfmu_builder_members(
        VEHICLE_SCRIPT, vehicle_structure(), _vehicle_module().VARIABLE_TABLE,
        {VEHICLE_EQUATIONS: pathlib.Path(str(vehicle.__file__))}, canGetAndSetFMUstate=True,
        canSerializeFMUstate=True)


def vehicle_native_model_description() -> bytes:
    """VehicleNative.fmu's modelDescription.xml: Vehicle.fmu's (the same variables, value references, units,
    ranges, start values and ModelStructure, from one catalogue), with its model identifier, no execution
    tool and the C files a host compiles (``<SourceFiles>``); and Model Exchange: the continuous states are
    the outputs X ... r, their derivatives the variables der(X) ... der(r) after the outputs
    (castor.vehicle.DERIVATIVES), no event indicator."""
    import xml.etree.ElementTree as ET

    from castor import vehicle
    root = ET.fromstring(_vehicle_members()["modelDescription.xml"])
    root.set("generationTool", f"castor-shimmy {package_version()}")
    root.set("description", "Planar vehicle carrying one or two castors: rigid body, main gear, S-turn program "
                            "(castor.vehicle's equations in C)")
    root.set("numberOfEventIndicators", "0")
    cosim = root.find("CoSimulation")
    variables = root.find("ModelVariables")
    structure = root.find("ModelStructure")
    if cosim is None or variables is None or structure is None:
        raise RuntimeError("Vehicle.fmu's model description has no <CoSimulation>, <ModelVariables> or "
                           "<ModelStructure>")
    cosim.set("modelIdentifier", VEHICLE_NATIVE_IDENTIFIER)
    cosim.set("needsExecutionTool", "false")
    me = ET.Element("ModelExchange", {
        "modelIdentifier": VEHICLE_NATIVE_IDENTIFIER, "needsExecutionTool": "false",
        "completedIntegratorStepNotNeeded": "false", "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "true", "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true"})
    root.insert(list(root).index(cosim), me)          # FMI 2.0's order: ModelExchange, then CoSimulation
    for interface in (me, cosim):
        files = ET.SubElement(interface, "SourceFiles")
        for name in VEHICLE_NATIVE_SOURCES:
            ET.SubElement(files, "File", {"name": name})
    index = {sv.get("name"): i for i, sv in enumerate(variables, start=1)}
    names = vehicle.variable_names()
    for name, (unit, description) in vehicle.DERIVATIVES.items():
        state = name[len("der("):-1]
        sv = ET.SubElement(variables, "ScalarVariable", {
            "name": name, "valueReference": str(names.index(name)), "description": description,
            "causality": "local", "variability": "continuous", "initial": "calculated"})
        ET.SubElement(sv, "Real", {"unit": unit, "derivative": str(index[state])})
        index[name] = len(variables)
    derivatives = ET.Element("Derivatives")       # after <Outputs>; depending on every state and input
    for name in vehicle.DERIVATIVES:
        ET.SubElement(derivatives, "Unknown", {"index": str(index[name])})
    outputs = structure.find("Outputs")
    structure.insert(list(structure).index(outputs) + 1 if outputs is not None else 0, derivatives)
    initial = structure.find("InitialUnknowns")
    if initial is None:
        raise RuntimeError("Vehicle.fmu's model description has no <InitialUnknowns>")
    for name in vehicle.DERIVATIVES:           # after every other (their indices are the largest)
        ET.SubElement(initial, "Unknown", {"index": str(index[name])})
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True).encode("utf-8")


def _compile_vehicle_native(sources: dict[str, bytes], compiler: list[str], target: str, flags: tuple[str, ...]
                            ) -> bytes:
    """VehicleNative.fmu's binary for ``target``, compiled from the sources (with their GUID header), cached."""
    from castor.native.toolchain import cached_build, run_compiler

    def build(out: pathlib.Path) -> None:
        with tempfile.TemporaryDirectory(prefix="castor_vehicle_native_") as tmp:
            for name, data in sources.items():
                (pathlib.Path(tmp) / name.rsplit("/", 1)[-1]).write_bytes(data)
            run_compiler([*compiler, *NATIVE_CFLAGS, *flags, *VEHICLE_NATIVE_SOURCES, "-lm"], out, pathlib.Path(tmp),
                         f"VehicleNative.fmu for {target}", timeout=300)

    key: list[bytes | str] = [target, " ".join(compiler + list(NATIVE_CFLAGS + flags)),
                              *[sources[k] for k in sorted(sources)]]
    _, data = cached_build(f"{VEHICLE_NATIVE_IDENTIFIER}-{target}.bin", key, build)
    return data


def build_vehicle_native_fmu(dest: str | pathlib.Path = DEFAULT_VEHICLE_NATIVE_PATH) -> pathlib.Path:
    """Build VehicleNative.fmu at ``dest``: Vehicle.fmu's vehicle in C (castor/native/csrc/vehicle_*.c), with
    binaries for linux64 and, with mingw-w64, win64 (as CastorNative.fmu's), and ``sources/``. It declares
    Vehicle.fmu's model description (same value references) and needs no Python: an SSP of
    CastorNative.fmu and VehicleNative.fmu runs in any FMI 2.0 host. A missing platform compiler leaves that
    platform out, with a NativePlatformWarning."""
    from castor.native.library import CSRC
    dest = _check_dest(dest)
    sources = {f"sources/{name}": (CSRC / name).read_bytes() for name in (*VEHICLE_NATIVE_SOURCES,
                                                                           *VEHICLE_NATIVE_HEADERS)}
    from castor.native.library import FMI_HEADERS
    sources.update({f"sources/{name}": (CSRC / name).read_bytes() for name in FMI_HEADERS})
    members = dict(sources)
    members["modelDescription.xml"] = vehicle_native_model_description()
    targets = native_targets()
    if "win64" not in targets:
        warnings.warn(f"VehicleNative.fmu is built without binaries/win64: {MINGW} is not installed "
                      "(Debian: apt-get install gcc-mingw-w64-x86-64)", NativePlatformWarning, stacklevel=2)
    members = _with_documentation(members, VEHICLE_BRIEF, sorted(targets))

    def with_guid(guid: str) -> dict[str, bytes]:
        header = (f"/* the GUID and model identifier of this build of VehicleNative.fmu (castor.build.builder) */\n"
                  f'#define CASTOR_GUID "{guid}"\n#define CASTOR_MODEL_IDENTIFIER "{VEHICLE_NATIVE_IDENTIFIER}"\n'
                  ).encode()
        compiled = {**sources, f"sources/{GUID_HEADER}": header}
        extra = {f"sources/{GUID_HEADER}": header}
        for folder, (compiler, flags, _name) in targets.items():
            suffix = ".dll" if folder.startswith("win") else ".so"
            extra[f"binaries/{folder}/{VEHICLE_NATIVE_IDENTIFIER}{suffix}"] = _compile_vehicle_native(
                compiled, compiler, folder, flags)
        return extra

    return _write_zip(dest, _with_guid(members, with_guid))
