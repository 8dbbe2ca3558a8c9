"""Build Castor.fmu with pythonfmu, carrying the model package in its resources."""

from __future__ import annotations

import pathlib
import shutil
import tempfile
import zipfile

__all__ = ["build_fmu", "build_chassis_fmu", "DEFAULT_CHASSIS_PATH", "REPO_ROOT", "SLAVE_SCRIPT", "DEFAULT_FMU_PATH", "BUNDLED_PACKAGE"]

PACKAGE_DIR = pathlib.Path(__file__).resolve().parents[1]           # src/castor
REPO_ROOT = PACKAGE_DIR.parents[1]
SLAVE_SCRIPT = REPO_ROOT / "fmu_src" / "castor_fmu_slave.py"
CHASSIS_SCRIPT = REPO_ROOT / "fmu_src" / "castor_chassis_slave.py"
DEFAULT_FMU_PATH = REPO_ROOT / "build" / "Castor.fmu"
DEFAULT_CHASSIS_PATH = REPO_ROOT / "build" / "Chassis.fmu"
BUNDLED_PACKAGE = "castor_fmu_physics"   # distinctive: FMUs in one process share sys.modules
EXCLUDED = ("derivation.py",)            # sympy derivation: not needed at run time


def _bundle_physics(dest: pathlib.Path, compile_kernel: bool) -> pathlib.Path:
    """Copy the physics package and compile its C kernel next to it (the FMU's run time
    then needs no compiler; without the library the FMU falls back to numpy)."""
    from castor.physics.kernel import LIBRARY_NAME, compile_library

    target = dest / BUNDLED_PACKAGE
    shutil.copytree(PACKAGE_DIR / "physics", target,
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.so", *EXCLUDED))
    if compile_kernel:
        compile_library(target / LIBRARY_NAME)
    return target


def build_fmu(dest: str | pathlib.Path = DEFAULT_FMU_PATH, compile_kernel: bool = True) -> pathlib.Path:
    """Build Castor.fmu at ``dest`` (a .fmu path) and return its path.

    The FMU holds the slave script, the physics package as
    ``castor_fmu_physics`` and a model description post-processed with
    units, ranges and a default experiment (0 to 1 s, step 1e-3 s).
    With ``compile_kernel`` the C kernel is compiled for this platform and
    carried in the resources (a missing compiler is then an error).
    """
    from pythonfmu.builder import FmuBuilder

    dest = _check_dest(dest, SLAVE_SCRIPT)
    with tempfile.TemporaryDirectory(prefix="castor_fmu_") as tmp:
        tmp_path = pathlib.Path(tmp)
        script = tmp_path / SLAVE_SCRIPT.name
        shutil.copy2(SLAVE_SCRIPT, script)
        package = _bundle_physics(tmp_path, compile_kernel)
        raw = tmp_path / "raw.fmu"
        FmuBuilder.build_FMU(script, dest=raw, project_files=[package],
                             canGetAndSetFMUstate=True, canSerializeFMUstate=True)
        _postprocess(raw, dest)
    return dest


def _check_dest(dest: str | pathlib.Path, script: pathlib.Path) -> pathlib.Path:
    dest = pathlib.Path(dest).resolve()
    if dest.suffix != ".fmu":
        raise ValueError(f"FMU path {str(dest)!r} is invalid: allowed a file name ending in .fmu")
    if not script.exists():
        raise FileNotFoundError(f"slave script {script} not found: building needs a source checkout")
    dest.parent.mkdir(parents=True, exist_ok=True)
    return dest


def build_chassis_fmu(dest: str | pathlib.Path = DEFAULT_CHASSIS_PATH) -> pathlib.Path:
    """Build Chassis.fmu (a lateral chassis for co-simulation with Castor.fmu) at ``dest``."""
    from pythonfmu.builder import FmuBuilder

    dest = _check_dest(dest, CHASSIS_SCRIPT)
    with tempfile.TemporaryDirectory(prefix="castor_chassis_") as tmp:
        tmp_path = pathlib.Path(tmp)
        script = tmp_path / CHASSIS_SCRIPT.name
        shutil.copy2(CHASSIS_SCRIPT, script)
        raw = tmp_path / "raw.fmu"
        FmuBuilder.build_FMU(script, dest=raw)
        _postprocess(raw, dest)
    return dest


def _postprocess(raw: pathlib.Path, dest: pathlib.Path) -> None:
    """Copy the FMU with its model description post-processed (units, ranges)."""
    from .model_description import postprocess_model_description
    with zipfile.ZipFile(raw) as src, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as out:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = postprocess_model_description(data.decode("utf-8")).encode("utf-8")
            out.writestr(item, data)
