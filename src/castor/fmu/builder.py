"""Build Castor.fmu with pythonfmu, carrying the model package in its resources.

Builds are reproducible: the same sources give a byte-identical FMU (sorted
zip members with fixed time stamps and permissions, a GUID derived from the
content, and a generation date taken from ``$SOURCE_DATE_EPOCH`` or left out).
"""

from __future__ import annotations

import datetime
import hashlib
import importlib.resources
import os
import pathlib
import re
import shutil
import tempfile
import uuid
import warnings
import zipfile
from typing import Callable

__all__ = ["build_fmu", "build_chassis_fmu", "DEFAULT_CHASSIS_PATH", "SLAVE_SCRIPT", "CHASSIS_SCRIPT",
           "DEFAULT_FMU_PATH", "BUNDLED_PACKAGE", "slave_script"]

PACKAGE_DIR = pathlib.Path(__file__).resolve().parents[1]           # castor/
SLAVE_SCRIPT = "castor_fmu_slave.py"
CHASSIS_SCRIPT = "castor_chassis_slave.py"
# Relative to the working directory, in a checkout as in an installed package.
DEFAULT_FMU_PATH = pathlib.Path("build") / "Castor.fmu"
DEFAULT_CHASSIS_PATH = pathlib.Path("build") / "Chassis.fmu"
BUNDLED_PACKAGE = "castor_fmu_physics"   # distinctive: FMUs in one process share sys.modules
EXCLUDED = ("derivation.py",)            # sympy derivation: not needed at run time
ZIP_DATE = (1980, 1, 1, 0, 0, 0)         # the earliest date a zip member can carry
# Members are stored, not deflated, as pythonfmu writes them: a master such as fmpy's simulate_fmu
# extracts the archive at every run, and inflating took 4x as long as copying (6.4 ms against
# 1.5 ms per run, benchmarks/bench_integration.py); the file grows from 0.33 to 1.0 MB.
ZIP_COMPRESSION = zipfile.ZIP_STORED
GUID_PLACEHOLDER = "{00000000-0000-0000-0000-000000000000}"


def slave_script(name: str) -> pathlib.Path:
    """Path of a slave script of ``castor.fmu.slave_sources`` (the top-level ``fmu_src/``
    of the source tree, shipped inside the wheel)."""
    resource = importlib.resources.files("castor.fmu.slave_sources") / name
    path = pathlib.Path(str(resource))
    if not path.is_file():
        raise FileNotFoundError(f"slave script {name} not found in castor.fmu.slave_sources ({path}): "
                                "the installation is incomplete; reinstall castor-shimmy")
    return path


def _bundle_physics(dest: pathlib.Path, compile_kernel: bool | None) -> pathlib.Path:
    """Copy the physics package and compile its C kernel next to it (the FMU's run time
    then needs no compiler; without the library the FMU falls back to numpy)."""
    from castor.physics.kernel import LIBRARY_NAME, compile_library

    target = dest / BUNDLED_PACKAGE
    shutil.copytree(PACKAGE_DIR / "physics", target,
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.so", *EXCLUDED))
    if compile_kernel is False:
        return target
    try:
        compile_library(target / LIBRARY_NAME, source_dir=target)
    except RuntimeError as exc:
        if compile_kernel:
            raise
        warnings.warn(f"castor: Castor.fmu is built without its C kernel and will run on numpy "
                      f"(about 25x slower): {exc}", RuntimeWarning, stacklevel=3)
    return target


def build_fmu(dest: str | pathlib.Path = DEFAULT_FMU_PATH, compile_kernel: bool | None = None,
              patched_export: bool | None = None) -> pathlib.Path:
    """Build Castor.fmu at ``dest`` (a .fmu path) and return its path.

    The FMU holds the slave script, the physics package as
    ``castor_fmu_physics`` and a model description post-processed with
    units, ranges and a default experiment (0 to 1 s, step 1e-3 s).

    ``compile_kernel``: True compiles the C kernel for this platform into the
    resources (a missing compiler is an error); None (the default) does so
    when a compiler works and otherwise warns and builds a numpy-only FMU;
    False never compiles.

    ``patched_export``: the FMI layer in ``binaries/linux64`` is pythonfmu's
    export layer compiled from ``pythonfmu_export/`` with its crash fixes
    (see PATCHES.md there). True requires it; None (the default) falls back
    to pythonfmu's stock binary with a warning when no C++ compiler or no
    Python headers exist; False always ships the stock binary.
    """
    return _build(SLAVE_SCRIPT, dest, patched_export, lambda tmp: [_bundle_physics(tmp, compile_kernel)],
                  _castor_structure, None, canGetAndSetFMUstate=True, canSerializeFMUstate=True)


def _build(script_name: str, dest: str | pathlib.Path, patched_export: bool | None,
           project_files: Callable[[pathlib.Path], list[pathlib.Path]], structure: Callable[[], dict],
           table: dict | None, **options: bool) -> pathlib.Path:
    """The common build: the slave script and project files in a temporary folder, pythonfmu's
    builder, then the post-processing (XML, export layer, reproducible zip) into ``dest``."""
    from pythonfmu.builder import FmuBuilder

    dest = _check_dest(dest)
    with tempfile.TemporaryDirectory(prefix="castor_fmu_") as tmp:
        tmp_path = pathlib.Path(tmp)
        script = tmp_path / script_name
        shutil.copyfile(slave_script(script_name), script)
        files = project_files(tmp_path)
        raw = tmp_path / "raw.fmu"
        with warnings.catch_warnings():
            # pythonfmu instantiates the slave to write the XML, and the dependency probe runs the
            # model in process: their kernel choice is not news here
            warnings.filterwarnings("ignore", message="castor: using the numpy backend")
            FmuBuilder.build_FMU(script, dest=raw, project_files=files, **options)
            model_structure = structure()
        _postprocess(raw, dest, _export_binary(patched_export), model_structure, table)
    return dest


def _castor_structure() -> dict:
    """Castor.fmu's output dependencies, measured on the model (castor.fmu.dependencies)."""
    from castor.physics.simulation import IMPULSE_DESCRIPTIONS
    from .dependencies import direct_feedthrough, initial_dependencies
    outputs, initial = direct_feedthrough(), initial_dependencies()
    for name in IMPULSE_DESCRIPTIONS:   # step-level: reported after doStep, 0 at the start
        outputs[name], initial[name] = [], []
    return {"outputs": outputs, "initial": initial}


# Chassis.fmu's dependencies follow from its equations: y and vy are states, v is the
# parameter v_forward, ay = (F - k y - c vy) / m feeds the force input through.
CHASSIS_OUTPUT_DEPENDENCIES = {"y": [], "vy": [], "ay": ["F"], "v": []}
CHASSIS_INITIAL_DEPENDENCIES = {"y": ["y_0"], "vy": ["vy_0"], "v": ["v_forward"],
                                "ay": ["m_chassis", "k_lateral", "c_lateral", "y_0", "vy_0", "F"]}


def _chassis_structure() -> dict:
    return {"outputs": CHASSIS_OUTPUT_DEPENDENCIES, "initial": CHASSIS_INITIAL_DEPENDENCIES}


def _chassis_table() -> dict:
    """Chassis.fmu's units and ranges, from its slave's VARIABLE_TABLE."""
    import importlib.util
    spec = importlib.util.spec_from_file_location("castor_chassis_slave_table", slave_script(CHASSIS_SCRIPT))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.VARIABLE_TABLE


def _export_binary(patched_export: bool | None) -> pathlib.Path | None:
    """The patched export layer to ship, or None for pythonfmu's stock binary."""
    if patched_export is False:
        return None
    from .export_layer import compile_export_layer
    try:
        return compile_export_layer()
    except RuntimeError as exc:
        if patched_export:
            raise
        warnings.warn(f"castor: the FMU ships pythonfmu's stock binary, which can crash its host at exit "
                      f"(see the README's known quirks): {exc}", RuntimeWarning, stacklevel=3)
        return None


def _check_dest(dest: str | pathlib.Path) -> pathlib.Path:
    dest = pathlib.Path(dest).resolve()
    if dest.suffix != ".fmu":
        raise ValueError(f"FMU path {str(dest)!r} is invalid: allowed a file name ending in .fmu")
    dest.parent.mkdir(parents=True, exist_ok=True)
    return dest


def build_chassis_fmu(dest: str | pathlib.Path = DEFAULT_CHASSIS_PATH,
                      patched_export: bool | None = None) -> pathlib.Path:
    """Build Chassis.fmu (a lateral chassis for co-simulation with Castor.fmu) at ``dest``
    (``patched_export`` as for :func:`build_fmu`)."""
    return _build(CHASSIS_SCRIPT, dest, patched_export, lambda tmp: [], _chassis_structure, _chassis_table())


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


def _normalize_header(xml_text: str) -> str:
    """The XML with a placeholder GUID and the generation date fixed or removed."""
    xml_text = re.sub(r'guid="[^"]*"', f'guid="{GUID_PLACEHOLDER}"', xml_text, count=1)
    date = _generation_date()
    replacement = f' generationDateAndTime="{date}"' if date else ""
    return re.sub(r'\s+generationDateAndTime="[^"]*"', replacement, xml_text, count=1)


def _postprocess(raw: pathlib.Path, dest: pathlib.Path, export_binary: pathlib.Path | None = None,
                 structure: dict | None = None, table: dict | None = None) -> None:
    """Write the FMU with its model description post-processed (units, ranges), the
    patched export layer (when given) in ``binaries/linux64``, and reproducible: sorted
    members, fixed dates and modes, content-derived GUID."""
    from .model_description import postprocess_model_description
    members: dict[str, bytes] = {}
    with zipfile.ZipFile(raw) as src:
        for item in src.infolist():
            if item.is_dir():
                continue
            data = src.read(item.filename)
            if item.filename == "modelDescription.xml":
                text = postprocess_model_description(data.decode("utf-8"), structure, table)
                data = _normalize_header(text).encode("utf-8")
            members[item.filename] = data
    if export_binary is not None:
        stock = [n for n in members if n.startswith("binaries/linux64/") and n.endswith(".so")]
        if len(stock) != 1:
            raise RuntimeError(f"expected one linux64 binary in the pythonfmu build, found {stock}")
        members[stock[0]] = export_binary.read_bytes()
    digest = hashlib.sha256()
    for name in sorted(members):
        digest.update(name.encode() + b"\0" + hashlib.sha256(members[name]).digest())
    guid = "{" + str(uuid.UUID(bytes=digest.digest()[:16], version=5)) + "}"
    members["modelDescription.xml"] = members["modelDescription.xml"].replace(
        GUID_PLACEHOLDER.encode(), guid.encode(), 1)
    tmp = dest.with_name(dest.name + ".part")
    with zipfile.ZipFile(tmp, "w", ZIP_COMPRESSION) as out:
        for name in sorted(members):
            info = zipfile.ZipInfo(name, date_time=ZIP_DATE)
            info.compress_type = ZIP_COMPRESSION
            executable = name.startswith("binaries/")
            info.external_attr = (0o100755 if executable else 0o100644) << 16
            info.create_system = 3     # unix, whatever the build host
            out.writestr(info, members[name])
    os.replace(tmp, dest)
