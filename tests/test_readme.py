"""The README stays true: every command in it runs and prints what it shows, its quick start is
CI's, and the interface document's generated tables are current."""

import os
import pathlib
import re
import shutil
import subprocess
import sys
import zipfile

import pytest

# every README command, run through the installed CLI: slow
pytestmark = [pytest.mark.slow]

REPO = pathlib.Path(__file__).resolve().parents[1]
README = (REPO / "README.md").read_text()
TEST_COMMAND = ".venv/bin/python -m pytest -q -n 2 --dist loadfile"
FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)


def _blocks() -> list[tuple[str, str]]:
    """The README's fenced blocks in order: (language, text)."""
    return [(m.group(1), m.group(2)) for m in FENCE.finditer(README)]


def _examples() -> list[tuple[str, str, str | None]]:
    """(language, code, the output shown after it or None) of every bash and python block except the
    quick start and the install (CI runs those itself: .ci/run installs the wheel, builds from an empty
    folder and runs the test command)."""
    blocks = _blocks()
    examples = []
    for i, (language, text) in enumerate(blocks):
        if language not in ("bash", "python") or "pip install" in text:
            continue
        shown = blocks[i + 1][1] if i + 1 < len(blocks) and blocks[i + 1][0] == "text" else None
        examples.append((language, text, shown))
    return examples


def test_the_readme_fits_on_a_first_visit():
    """About 200 lines (250 at most); the rest lives under docs/, and every page it links exists."""
    assert len(README.splitlines()) <= 250
    for link in re.findall(r"\]\((docs/[^)#]+)\)", README):
        assert (REPO / link).is_file(), link


def test_quick_start_has_two_commands_and_ci_runs_the_test_command():
    block = README.split("## Quick start")[1].split("```bash")[1].split("```")[0].strip().splitlines()
    assert len(block) == 2 and "castor build" in block[0] and "castor figure 6" in block[0]
    assert block[1] == TEST_COMMAND
    assert TEST_COMMAND in (REPO / ".ci" / "run").read_text()


def _quick_start_builds() -> list[str]:
    """The FMUs the quick start's first command builds, as names in build/ (`castor build [--native]`)."""
    first = README.split("## Quick start")[1].split("```bash")[1].split("```")[0].strip().splitlines()[0]
    commands = [part.split() for part in first.split("&&") if "castor build" in part]
    return ["CastorNative.fmu" if "--native" in words else "Castor.fmu" for words in commands]


def test_the_quick_start_builds_what_the_first_fmu_run_uses():
    """The first FMU run (fmpy and the C host) opens build/CastorNative.fmu: the quick start builds it
    (it built Castor.fmu only, and the next section's first line was a FileNotFoundError)."""
    first_run = README.split("## A first FMU run")[1].split("\n## ")[0]
    used = set(re.findall(r"build/(\w+\.fmu)", first_run))
    assert used and used <= set(_quick_start_builds()), (used, _quick_start_builds())


def test_the_c_hosts_build_output_is_ignored_by_git():
    """The README's `cc ... -o fmu_host` leaves ./fmu_host in the clone: .gitignore covers it."""
    binary = re.search(r"^cc .* -o (\S+) ", README, re.M).group(1)
    proc = subprocess.run(["git", "check-ignore", "-q", "--no-index", binary], cwd=REPO)
    if proc.returncode == 128:
        pytest.skip("not a git checkout")
    assert proc.returncode == 0, f"{binary} (the README's C host) is not git-ignored"


@pytest.fixture(scope="module")
def workdir(tmp_path_factory, castor_fmu, native_fmu) -> pathlib.Path:
    """A user's folder after the quick start: in build/ the FMUs its first command builds (no more,
    so that a README command that needs another fails here), the examples beside."""
    folder = tmp_path_factory.mktemp("readme")
    (folder / "build").mkdir()
    built = {"Castor.fmu": castor_fmu, "CastorNative.fmu": native_fmu}
    for name in _quick_start_builds():
        shutil.copy(built[name], folder / "build" / name)
    (folder / "examples").symlink_to(REPO / "examples")
    return folder


@pytest.mark.parametrize("index", range(len(_examples())))
def test_every_readme_command_runs_and_prints_what_the_readme_shows(workdir, index):
    """Each bash block line by line in the user's folder with the installed `castor` and this Python on
    PATH, each python block as a script: exit status 0, and the output equal to the text block shown
    after it (the numbers a user reads there are what the command prints)."""
    language, code, shown = _examples()[index]
    env = dict(os.environ, PATH=f"{pathlib.Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    if language == "python":
        proc = subprocess.run([sys.executable, "-c", code], cwd=workdir, env=env, capture_output=True, text=True,
                              timeout=300)
        outputs = [proc]
    else:
        outputs = []
        for line in code.strip().splitlines():
            outputs.append(subprocess.run(["bash", "-c", line], cwd=workdir, env=env, capture_output=True, text=True,
                                          timeout=300))
            assert outputs[-1].returncode == 0, (line, outputs[-1].stderr[-2000:])
    assert all(p.returncode == 0 for p in outputs), [p.stderr[-2000:] for p in outputs]
    if shown is not None:
        printed = "".join(p.stdout for p in outputs)
        assert printed.strip() == shown.strip(), printed


def test_the_interface_documents_tables_are_current(castor_fmu):
    """docs/fmu_interface.md's variable table (from the built model description) and its saved-state
    table (from the schema) are what the generator writes today."""
    from castor.build.model_description import update_docs
    xml_text = zipfile.ZipFile(castor_fmu).read("modelDescription.xml").decode("utf-8")
    text = (REPO / "docs" / "fmu_interface.md").read_text()
    assert text == update_docs(text, xml_text), (
        "docs/fmu_interface.md is stale: "
        "python -m castor.build.model_description build/Castor.fmu docs/fmu_interface.md")
