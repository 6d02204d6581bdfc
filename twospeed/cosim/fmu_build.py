"""Build, post-process and validate the FMUs of fmu_src/ (the transmission and its companions).

    twospeed fmu build [--fmi {2,3,both}] [--out DIR] [--stock-library] [--variables-table]
    python build_fmu.py ...            # the same, from a checkout

It works from any folder with the installed package: the FMU sources and the
build tools ship inside it (``twospeed/cosim/fmu_build_data/``: in a checkout, links to
``fmu_src/`` and ``buildtools/``; in a wheel, copies). The C and C++ compilers
and cmake are checked before anything is built (:func:`missing_build_tools`).

Steps: pythonfmu builds the co-simulation FMU (no external tool, FMU state get/
set and serialize) with its Python payload - the slave, the support module,
pythonfmu's Python side and a copy of the ``twospeed`` package - under module
names of its own (``buildtools/module_isolation.py``: FMUs of any build share a
host process), the slave's numba kernels compiled into the package copy first
(twospeed/core/numba_cache.py: the FMU starts without compiling, from any
folder); the modelDescription.xml gets unit definitions and ``unit`` attributes
(taken from the ``[unit]`` at the end of each variable's description) and a
default experiment, and every output computed by initialization
(``initial="calculated"``) is listed in ModelStructure/InitialUnknowns; our
export library of ``buildtools/`` replaces the stock binary (exit crash,
exceptions, the FMI state machine, getReal/setReal of published values without
Python) and the binaries of other platforms (pythonfmu's stock win64 DLL) are
dropped; the bootstrap binary of ``buildtools/fmu_bootstrap.c`` goes in front of
it, with the record of this Python (resources/python_environment.txt: hosts
that are not Python processes load it); the FMU file is written with mode 0644;
then fmpy validates the FMU. The exit code is the number of problems found (0 =
valid FMUs).

``--fmi 3`` (or ``both``) builds the transmission as an FMI 3.0 co-simulation
FMU too, ``TwoSpeedTransmission3.fmu``: pythonfmu3 on the thin adapter
fmu_src/TwoSpeedTransmission3.py, which runs the FMI 2.0 slave (carried in its
resources with pythonfmu's Python side and the same compiled kernels); unit
definitions and the default experiment are added, our build of pythonfmu3's
export library (``buildtools/pythonfmu3-export/``) replaces the stock binary
and the bootstrap binary goes in front of it (compiled for FMI 3.0), then fmpy
validates it.
"""

from __future__ import annotations

import argparse
import functools
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from typing import Any

#: the package whose copy every FMU carries (this module sits in its ``cosim/``)
PACKAGE = Path(__file__).resolve().parents[1]
#: the FMU sources and build tools shipped with the package (links into the checkout, copies in a wheel)
BUILD_DATA = Path(__file__).resolve().parent / "fmu_build_data"
FMU_SRC = BUILD_DATA / "fmu_src"
BUILDTOOLS = BUILD_DATA / "buildtools"
#: Carried in every FMU's resources next to the slave (ranges, log categories).
SUPPORT_MODULE = FMU_SRC / "twospeed_fmi_support.py"
#: The only platform whose binary is built with our fixes.
PLATFORM = "linux64"
#: The same platform under FMI 3.0's name.
PLATFORM_FMI3 = "x86_64-linux"
FMU_FILE_MODE = 0o644
SLAVES = ("TwoSpeedTransmission", "TurboshaftEngine", "MainRotor")

#: FMI unit name -> (SI base-unit exponents, factor to SI).
UNITS: dict[str, tuple[dict[str, int], float]] = {
    "1": ({}, 1.0),
    "m": ({"m": 1}, 1.0),
    "s": ({"s": 1}, 1.0),
    "rad": ({"rad": 1}, 1.0),
    "deg": ({"rad": 1}, 0.017453292519943295),
    "rad/s": ({"rad": 1, "s": -1}, 1.0),
    "N": ({"kg": 1, "m": 1, "s": -2}, 1.0),
    "N.m": ({"kg": 1, "m": 2, "s": -2}, 1.0),
    "N.m/rad": ({"kg": 1, "m": 2, "s": -2, "rad": -1}, 1.0),
    "Pa": ({"kg": 1, "m": -1, "s": -2}, 1.0),
    "kg/m3": ({"kg": 1, "m": -3}, 1.0),
    "kg.m2": ({"kg": 1, "m": 2}, 1.0),
    "N.m.s/rad": ({"kg": 1, "m": 2, "s": -1, "rad": -1}, 1.0),
    "N.m.s2": ({"kg": 1, "m": 2}, 1.0),
    "W": ({"kg": 1, "m": 2, "s": -3}, 1.0),
}

DEFAULT_EXPERIMENT = {"startTime": "0", "stopTime": "0.1", "stepSize": "0.001"}


def build_one(name: str, dest: Path) -> Path:
    """Run pythonfmu's builder on fmu_src/<name>.py; returns the .fmu path."""
    import pythonfmu

    return _build_isolated(pythonfmu.FmuBuilder, name, {name: FMU_SRC / f"{name}.py"}, [pythonfmu], dest,
                           kernels_of=name, canGetAndSetFMUstate=True, canSerializeFMUstate=True)


def _build_isolated(builder: Any, slave: str, slaves: dict[str, Path], bases: list[Any], dest: Path, *,
                    kernels_of: str, **flags: bool) -> Path:
    """pythonfmu's (pythonfmu3's) ``builder`` on ``slaves[slave]``, the FMU's payload staged under its own module
    names; ``flags`` are the builder's state capabilities (FMI 2.0 and 3.0 spell them differently)."""
    with tempfile.TemporaryDirectory() as tmp:
        stage, renames = _stage_payload(Path(tmp), slaves, bases, slave=kernels_of)
        fmu = Path(builder.build_FMU(slaves[slave], dest=dest, project_files=_project_files(stage, renames),
                                     needsExecutionTool=False, canHandleVariableCommunicationStepSize=True, **flags))
    _adopt_isolated_modules(fmu, renames, slave=slave)
    return fmu


def _stage_payload(tmp: Path, slaves: dict[str, Path], bases: list[Any], *, slave: str) -> tuple[Path, dict[str, str]]:
    """The FMU's Python payload under its own module names (buildtools/module_isolation.py), in ``tmp/stage``:
    the slave modules, the support module, pythonfmu's (and pythonfmu3's) Python side and a copy of twospeed/,
    with the slave's compiled kernels if it ships them. Returns the stage and the renames."""
    clean = tmp / "clean"
    # the FMU carries the library's sources only: no bytecode or numba caches of this machine
    shutil.copytree(PACKAGE, clean / "twospeed",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc", BUILD_DATA.name, "_numba_cache"))
    modules: dict[str, Path] = {"twospeed": clean / "twospeed", "twospeed_fmi_support": SUPPORT_MODULE, **slaves}
    for base in bases:  # pythonfmu's Python side: the slaves' base classes (its builder adds its own, dropped later)
        package = clean / base.__name__
        package.mkdir()
        for source in Path(base.__file__).parent.glob("*.py"):
            shutil.copy2(source, package)
        modules[base.__name__] = package
    stage = tmp / "stage"
    renames = _load_module(BUILDTOOLS / "module_isolation.py").stage_isolated(modules, stage)
    if slave in SHIPS_KERNELS:
        ship_kernels(slave, stage, renames)
    return stage, renames


def _project_files(stage: Path, renames: dict[str, str]) -> list[Path]:
    """The staged modules as pythonfmu's project files (copied into resources/)."""
    return [stage / (new + ".py") if (stage / (new + ".py")).is_file() else stage / new for new in renames.values()]


def _adopt_isolated_modules(fmu: Path, renames: dict[str, str], *, slave: str) -> None:
    """Drop the copies pythonfmu's builder adds under the shared names (the slave script, its own Python side)
    and point resources/slavemodule.txt at the slave's own module name."""
    from twospeed.cosim.fmu_archive import rewrite_archive

    shared = [f"resources/{name}" for name in renames]
    with zipfile.ZipFile(fmu) as zf:
        dropped = [n for n in zf.namelist() if any(n == f"{s}.py" or n.startswith(f"{s}/") for s in shared)]
    rewrite_archive(fmu, {**dict.fromkeys(dropped), "resources/slavemodule.txt": (renames[slave].encode(), 0o644)},
                    file_mode=FMU_FILE_MODE)


#: The FMI 3.0 export of fmu_src/<FMI3_SLAVE>.py wraps the FMI 2.0 slave of fmu_src/<FMI3_CORE>.py.
FMI3_SLAVE = "TwoSpeedTransmission3"
FMI3_CORE = "TwoSpeedTransmission"


def build_fmi3(dest: Path) -> Path:
    """Run pythonfmu3's builder on fmu_src/TwoSpeedTransmission3.py; returns the .fmu path.

    The resources carry what the adapter imports: the FMI 2.0 slave and its
    support module, the library (with the compiled kernels) and pythonfmu's
    Python side (the FMI 2.0 slave's base class) besides pythonfmu3's, all under the FMU's own names.
    """
    import pythonfmu
    import pythonfmu3

    slaves = {FMI3_SLAVE: FMU_SRC / f"{FMI3_SLAVE}.py", FMI3_CORE: FMU_SRC / f"{FMI3_CORE}.py"}
    return _build_isolated(pythonfmu3.FmuBuilder, FMI3_SLAVE, slaves, [pythonfmu, pythonfmu3], dest,
                           kernels_of=FMI3_CORE, canGetAndSetFMUState=True, canSerializeFMUState=True)


#: slaves whose FMU carries its compiled kernels (twospeed.core.numba_cache), and the runs that compile them:
#: every clutch law, with the linear and a power-law clutch (two specializations of the compiled loop)
SHIPS_KERNELS = ("TwoSpeedTransmission",)
_WARM_UP_RUNS = tuple({"clutch_law": law, "clutch_exponent_a": a, "clutch_exponent_b": b, "clutch_exponent_c": c}
                      for law in ("displacement", "velocity", "locked", "sprag")
                      for a, b, c in ((1.0, 1.0, 0.0), (1.5, 0.7, 0.5)))
_WARM_UP_SCRIPT = r"""
import importlib, json, sys
stage, package, slave_module, name, runs = sys.argv[1:5] + [json.loads(sys.argv[5])]
sys.path.insert(0, stage)  # the FMU's payload under its own names: the kernels compile under the names they run by
module = importlib.import_module(slave_module)
assert sys.modules[package].__file__.startswith(stage), f"warm-up imported {sys.modules[package].__file__}"
assert "twospeed" not in sys.modules and "pythonfmu" not in sys.modules, "the payload imported a shared name"
for run in runs:
    slave = getattr(module, name)(instance_name="warm-up")
    for key, value in run.items():
        setattr(slave, key, value)
    slave.setup_experiment(0.0)
    slave.exit_initialization_mode()
    if not slave.do_step(0.0, 1e-3):
        raise SystemExit(f"warm-up run {run} failed")
"""


def ship_kernels(name: str, stage: Path, renames: dict[str, str]) -> None:
    """Compile the slave's numba kernels into the staged package copy (see twospeed/core/numba_cache.py).

    A fresh interpreter imports the staged payload with NUMBA_CACHE_DIR in it and runs
    the slave once per entry of _WARM_UP_RUNS; the FMU then starts without compiling.
    """
    from twospeed.core.numba_cache import SHIPPED_DIRNAME, record_shipped_digest

    package = stage / renames["twospeed"]
    shipped = package / SHIPPED_DIRNAME
    env = {**os.environ, "NUMBA_CACHE_DIR": str(shipped)}
    subprocess.run([sys.executable, "-c", _WARM_UP_SCRIPT, str(stage), renames["twospeed"], renames[name], name,
                    json.dumps(_WARM_UP_RUNS)], env=env, check=True)
    if not any(shipped.rglob("*.nbi")):
        raise RuntimeError(f"the warm-up of {name} left no compiled kernels in {shipped}")
    record_shipped_digest(package)


@functools.cache
def _load_module(path: Path) -> Any:
    """Import a helper of this repository by its path, once (buildtools/ and fmu_src/ are not packages)."""
    spec = importlib.util.spec_from_file_location(f"twospeed_buildtools_{path.stem}", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def postprocess_model_description(xml_bytes: bytes) -> tuple[bytes, list[str]]:
    """Add UnitDefinitions, unit attributes and a DefaultExperiment; returns (xml, problems)."""
    root = ET.fromstring(xml_bytes)
    problems: list[str] = []
    used: list[str] = []
    for sv in root.iter("ScalarVariable"):
        real = sv.find("Real")
        unit = _load_module(SUPPORT_MODULE).unit_of(sv.get("description", ""))
        if real is None:
            continue
        if unit is None:
            problems.append(f"variable {sv.get('name')}: description has no [unit]")
            continue
        if unit not in UNITS:
            problems.append(f"variable {sv.get('name')}: unit {unit!r} is not in build_fmu.UNITS")
            continue
        real.set("unit", unit)
        if unit not in used:
            used.append(unit)
    _insert_units_and_experiment(root, used)
    _write_initial_unknowns(root)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True), problems


def _insert_units_and_experiment(root: ET.Element, used: list[str]) -> None:
    """UnitDefinitions of the used units after CoSimulation, DefaultExperiment before ModelVariables (FMI 2.0/3.0)."""
    for old in root.findall("UnitDefinitions") + root.findall("DefaultExperiment"):
        root.remove(old)
    units = ET.Element("UnitDefinitions")
    for unit in sorted(used):
        exponents, factor = UNITS[unit]
        element = ET.SubElement(units, "Unit", {"name": unit})
        attrib = {k: str(v) for k, v in exponents.items()}
        if factor != 1.0:
            attrib["factor"] = repr(factor)
        ET.SubElement(element, "BaseUnit", attrib)
    children = list(root)
    cs_index = next(i for i, c in enumerate(children) if c.tag == "CoSimulation")
    root.insert(cs_index + 1, units)
    children = list(root)
    mv_index = next(i for i, c in enumerate(children) if c.tag == "ModelVariables")
    root.insert(mv_index, ET.Element("DefaultExperiment", DEFAULT_EXPERIMENT))


def postprocess_model_description_fmi3(xml_bytes: bytes) -> tuple[bytes, list[str]]:
    """FMI 3.0: UnitDefinitions for the Float64 units (pythonfmu3 writes unit attributes, not their definitions)
    and a DefaultExperiment; returns (xml, problems)."""
    root = ET.fromstring(xml_bytes)
    variables = root.find("ModelVariables")
    assert variables is not None, "pythonfmu3 writes ModelVariables"
    problems: list[str] = []
    used: list[str] = []
    for element in variables.iter("Float64"):
        unit = element.get("unit")
        if unit is None:
            problems.append(f"variable {element.get('name')}: no unit (its description has no [unit])")
        elif unit not in UNITS:
            problems.append(f"variable {element.get('name')}: unit {unit!r} is not in build_fmu.UNITS")
        elif unit not in used:
            used.append(unit)
    _insert_units_and_experiment(root, used)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True), problems


def _write_initial_unknowns(root: ET.Element) -> None:
    """List every output with initial="calculated" in ModelStructure/InitialUnknowns (depends on all knowns)."""
    structure = root.find("ModelStructure")
    assert structure is not None, "pythonfmu writes a ModelStructure"
    for old in structure.findall("InitialUnknowns"):
        structure.remove(old)
    unknowns = ET.Element("InitialUnknowns")
    for index, sv in enumerate(root.iter("ScalarVariable"), start=1):
        if sv.get("causality") == "output" and sv.get("initial") == "calculated":
            ET.SubElement(unknowns, "Unknown", {"index": str(index)})
    if len(unknowns):
        children = list(structure)
        after = next((i + 1 for i, c in enumerate(children) if c.tag in ("Outputs", "Derivatives")), 0)
        structure.insert(after, unknowns)


def rewrite_model_description(fmu: Path, *, fmi_version: int = 2) -> list[str]:
    """Post-process modelDescription.xml inside the FMU in place; returns problems."""
    from twospeed.cosim.fmu_archive import rewrite_archive

    postprocess = postprocess_model_description if fmi_version == 2 else postprocess_model_description_fmi3
    platform = PLATFORM if fmi_version == 2 else PLATFORM_FMI3
    with zipfile.ZipFile(fmu) as zin:
        description, problems = postprocess(zin.read("modelDescription.xml"))
        # stock binaries without our fixes are not shipped
        foreign = [n for n in zin.namelist() if n.startswith("binaries/") and not n.startswith(f"binaries/{platform}/")]
    rewrite_archive(fmu, {"modelDescription.xml": (description, 0o644), **dict.fromkeys(foreign)},
                    file_mode=FMU_FILE_MODE)
    return problems


def install_fixed_library(fmu: Path, *, fmi_version: int = 2) -> list[str]:
    """Put buildtools/'s fixed pythonfmu (FMI 2.0) or pythonfmu3 (FMI 3.0) export library into the FMU; returns
    problems."""
    path = BUILDTOOLS / ("pythonfmu_export.py" if fmi_version == 2 else "pythonfmu3_export.py")
    if not path.is_file():
        return [f"{path} is missing: the FMU would carry pythonfmu's stock library (exit crash, fmi2Fatal)"]
    module = _load_module(path)
    try:
        module.install_into_fmu(fmu)
    except module.ExportBuildError as exc:
        return [f"could not build the fixed pythonfmu export library: {exc}"]
    if not module.fmu_has_fixed_library(fmu):
        return [f"{fmu}: the fixed export library is not installed"]
    return []


#: modules the FMUs import at run time (pythonfmu travels in resources/): the bootstrap checks them at
#: fmi2Instantiate / fmi3InstantiateCoSimulation and names the missing one
REQUIRED_MODULES = ("numpy", "numba", "scipy")


def install_bootstrap(fmu: Path) -> list[str]:
    """Put buildtools/'s bootstrap binary and the record of this Python into the FMU; returns problems."""
    from twospeed.cosim.fmu_environment import record_of

    module = _load_module(BUILDTOOLS / "fmu_bootstrap.py")
    try:
        module.install_bootstrap(fmu, record_of(sys.executable, requires=REQUIRED_MODULES))
    except (module.BootstrapBuildError, ValueError, RuntimeError) as exc:
        return [f"could not install the bootstrap binary: {exc}"]
    return []


def validate(fmu: Path) -> list[str]:
    """fmpy's static validation of the model description (schema, structure, units)."""
    from fmpy.validation import validate_fmu

    return list(validate_fmu(str(fmu)))


def variables_table(fmu: Path) -> str:
    """A Markdown table of the FMU's variables (name, causality, type, unit, start, min, max, description)."""
    with zipfile.ZipFile(fmu) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
    lines = ["| name | causality | type | unit | start | min | max | description |",
             "|---|---|---|---|---|---|---|---|"]
    for sv in root.iter("ScalarVariable"):
        kind = next(iter(sv))
        text = _load_module(SUPPORT_MODULE).UNIT_PATTERN.sub("", sv.get("description", "")).strip().replace("|", "/")
        start = kind.get("start", "") if sv.get("initial") != "calculated" else "(calculated)"
        lines.append(f"| `{sv.get('name')}` | {sv.get('causality')} | {kind.tag} | {kind.get('unit', '')} | "
                     f"{start} | {kind.get('min', '')} | {kind.get('max', '')} | {text} |")
    return "\n".join(lines) + "\n"


#: the tools a build runs, what each is for, and how to get it
BUILD_TOOLS = (
    ("cmake", ("cmake",), "the export libraries: pip install cmake, or apt-get install cmake"),
    ("C++ compiler", ("CXX", "c++", "g++"), "the export libraries: apt-get install g++ (or set CXX)"),
    ("C compiler", ("CC", "gcc", "cc"), "the bootstrap binary: apt-get install gcc (or set CC)"),
)


def missing_build_tools(*, stock_library: bool = False) -> list[str]:
    """One line per tool the build needs and cannot find (a variable names the tool, else the first on PATH),
    and one if patch-ng, which applies the export libraries' patch series, is not installed."""
    missing = []
    for tool, candidates, hint in BUILD_TOOLS:
        if stock_library and tool != "C compiler":
            continue
        named = [os.environ[c] for c in candidates if c.isupper() and os.environ.get(c)]
        found = [shutil.which(c) for c in (named or [c for c in candidates if not c.isupper()])]
        if not any(found):
            missing.append(f"{tool} not found ({', '.join(named or candidates)}); needed for {hint}")
    if not stock_library and importlib.util.find_spec("patch_ng") is None:
        missing.append("patch-ng not installed; needed for the export libraries (our patch series on the upstream "
                       "sources): pip install 'twospeed[fmu]', or pip install patch-ng")
    return missing


def build_fmus(dest: Path, *, fmi: str = "2", stock_library: bool = False, print_variables: bool = False) -> int:
    """Build the FMUs of ``fmi`` ("2": the FMI 2.0 ones, "3": the FMI 3.0 transmission, "both") into ``dest``;
    prints one line per FMU and per problem, returns the number of problems."""
    dest.mkdir(parents=True, exist_ok=True)
    problems: list[str] = []
    builds = [(name, 2) for name in SLAVES] if fmi in ("2", "both") else []
    builds += [(FMI3_SLAVE, 3)] if fmi in ("3", "both") else []
    for index, (name, fmi_version) in enumerate(builds, start=1):
        print(f"[{index}/{len(builds)}] building {name} (FMI {fmi_version}.0) ...", flush=True)
        fmu = build_one(name, dest.resolve()) if fmi_version == 2 else build_fmi3(dest.resolve())
        found = rewrite_model_description(fmu, fmi_version=fmi_version)
        if not stock_library:
            found += install_fixed_library(fmu, fmi_version=fmi_version)
        found += install_bootstrap(fmu)
        found += validate(fmu)
        for problem in found:
            print(f"{fmu.name}: {problem}", file=sys.stderr)
        print(f"{fmu}: {len(found)} problem(s)")
        if print_variables and fmi_version == 2:
            print(f"### {name}\n\n{variables_table(fmu)}")
        problems += found
    return len(problems)


def add_build_options(parser: argparse.ArgumentParser) -> None:
    """The options of ``twospeed fmu build`` (and build_fmu.py)."""
    parser.add_argument("--out", "--dest", dest="out", type=Path, default=Path("dist"),
                        help="output folder (default: dist/ in the working folder)")
    parser.add_argument("--fmi", choices=("2", "3", "both"), default="2",
                        help=f"2: the FMI 2.0 FMUs of {', '.join(SLAVES)} (default); 3: the FMI 3.0 transmission "
                             f"{FMI3_SLAVE}.fmu; both: all of them")
    parser.add_argument("--stock-library", action="store_true",
                        help="keep pythonfmu's stock export library (not recommended: exit crash, fmi2Fatal)")
    parser.add_argument("--variables-table", action="store_true",
                        help="also print a Markdown table of the variables (for fmu_src/README.md)")


def main(argv: list[str] | None = None) -> int:
    """build_fmu.py: the build's exit code is its number of problems (a missing tool: one line each, code 2)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_build_options(parser)
    args = parser.parse_args(argv)
    missing = missing_build_tools(stock_library=args.stock_library)
    for line in missing:
        print(f"build_fmu: error: {line}", file=sys.stderr)
    if missing:
        return 2
    return build_fmus(args.out, fmi=args.fmi, stock_library=args.stock_library,
                      print_variables=args.variables_table)
