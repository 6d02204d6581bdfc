"""Draw docs/architecture.png: the package's layers, their modules and the four ways a call reaches the kernel.

    .venv/bin/python docs/make_architecture_figure.py

Every box names a real module or folder (checked against the tree before drawing, so a rename fails here);
the layers are the ones tests/test_layers.py enforces, bottom (model) to top (cli).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "architecture.png"


@dataclass(frozen=True)
class Box:
    """A module (or folder, or outside actor) drawn at (x, y), in the figure's data units."""

    label: str
    x: float
    y: float
    paths: tuple[str, ...] = ()
    """The repository paths it stands for (none: outside the repository, e.g. the FMI importer)."""
    width: float = 1.75


#: Layer bands, bottom up: (name, what it holds, y of its lower edge, y of its upper edge, x extent, label side).
LAYERS: tuple[tuple[str, str, float, float, tuple[float, float], str], ...] = (
    ("model/", "physics as data and laws", 1.0, 2.1, (0.0, 20.5), "right"),
    ("core/", "compiled (numba) integrators", 2.25, 3.95, (0.0, 20.5), "right"),
    ("analysis/", "protocols and studies", 4.2, 6.05, (0.0, 15.8), "right"),
    ("plotting/", "the only matplotlib importer", 6.2, 6.95, (0.0, 15.8), "right"),
    ("cosim/", "the FMI import side", 7.1, 9.3, (0.0, 15.8), "left"),
    ("cli.py", "thin adapters", 9.45, 10.25, (0.0, 15.8), "right"),
)

BOXES: dict[str, Box] = {
    # outside the package: who calls
    "user": Box("shell: twospeed ...", 3.0, 11.3, (), 2.4),
    "toml": Box("scenarios/*.toml", 7.4, 11.3, ("scenarios",), 2.0),
    "importer": Box("FMI importer: fmpy,\nOMSimulator, libcosim", 18.3, 11.3, (), 3.2),
    # cli
    "cli": Box("cli.py (+ __main__.py)", 4.3, 9.85, ("twospeed/cli.py", "twospeed/__main__.py"), 3.0),
    # cosim
    "scenario": Box("scenario (schema)", 7.4, 8.8, ("twospeed/cosim/scenario.py",), 1.9),
    "runner": Box("runner", 9.9, 8.8, ("twospeed/cosim/runner.py",), 1.4),
    "system": Box("system (master)", 11.55, 8.8, ("twospeed/cosim/system.py",), 1.7),
    "cosim_rest": Box("ssp, figures, report,\nfmu_environment, fmu_archive", 14.1, 8.75,
                      tuple(f"twospeed/cosim/{m}.py" for m in ("ssp", "figures", "report", "fmu_environment",
                                                                "fmu_archive")), 2.9),
    "driver": Box("driver (sweep, run-up)", 10.2, 7.6, ("twospeed/cosim/driver.py",), 2.5),
    "fmu": Box("fmu (fmpy)", 13.4, 7.6, ("twospeed/cosim/fmu.py",), 1.6),
    # plotting
    "plotting": Box("plotting/ (atlas)", 9.6, 6.57, ("twospeed/plotting",), 1.9),
    # analysis
    "sweep": Box("sweep (sweep, study)", 1.5, 5.55, ("twospeed/analysis/sweep.py",), 2.3),
    "results": Box("results (CSV, JSON)", 3.95, 5.55, ("twospeed/analysis/results.py",), 2.2),
    "frequency_response": Box("frequency_response", 6.6, 5.55, ("twospeed/analysis/frequency_response.py",), 2.3),
    "attractors": Box("attractors/, atlas", 9.0, 5.55, ("twospeed/analysis/attractors",
                                                          "twospeed/analysis/atlas.py"), 1.9),
    "claims": Box("claims, claim_relations", 11.4, 5.55,
                  ("twospeed/analysis/claims.py", "twospeed/analysis/claim_relations.py"), 2.7),
    "protocol": Box("protocol (settings)", 14.2, 5.55, ("twospeed/analysis/protocol.py",), 2.2),
    "jumps": Box("jumps", 12.4, 4.65, ("twospeed/analysis/jumps.py",), 1.1),
    "point_runner": Box("point_runner", 1.5, 4.65, ("twospeed/analysis/point_runner.py",), 1.9),
    "settled": Box("settled", 3.95, 4.65, ("twospeed/analysis/settled.py",), 1.3),
    "continuation": Box("continuation/", 6.6, 4.65, ("twospeed/analysis/continuation",), 1.9),
    "nonlinear": Box("nonlinear/", 9.0, 4.65, ("twospeed/analysis/nonlinear",), 1.6),
    # the FMU column (outside the package: the slaves over its public API)
    "bootstrap": Box("buildtools/: fmu_bootstrap.c,\npythonfmu export (C++)", 18.3, 8.85, ("buildtools",), 3.4),
    "slave": Box("fmu_src/\nTwoSpeedTransmission", 17.15, 7.5, ("fmu_src/TwoSpeedTransmission.py",), 2.0),
    "slave3": Box("TwoSpeedTransmission3\n(FMI 3.0 adapter)", 19.4, 7.5, ("fmu_src/TwoSpeedTransmission3.py",), 2.0),
    "companions": Box("TurboshaftEngine,\nMainRotor (components)", 18.9, 6.0,
                      ("fmu_src/TurboshaftEngine.py", "fmu_src/MainRotor.py"), 2.6),
    # core
    "metrics": Box("metrics", 1.2, 3.5, ("twospeed/core/metrics.py",), 1.3),
    "kernels": Box("kernels: the time-stepping loop; rk4: the step and its tangent;\n"
                   "chain: the stage (incidence matrix); excitation; statistics; model_constants", 6.6, 2.68,
                   tuple(f"twospeed/core/{m}.py" for m in ("kernels", "rk4", "chain", "excitation", "statistics",
                                                          "model_constants")), 7.4),
    "shooting": Box("shooting (map, tangent)", 6.6, 3.5, ("twospeed/core/shooting.py",), 2.5),
    "step_rule": Box("step_rule", 9.3, 3.5, ("twospeed/core/step_rule.py",), 1.4),
    "numba_cache": Box("numba_cache", 11.2, 3.5, ("twospeed/core/numba_cache.py",), 1.7),
    "ensemble": Box("ensemble (many starts)", 14.0, 3.5, ("twospeed/core/ensemble.py",), 2.4),
    "drive": Box("drive (FMU step)", 17.2, 2.68, ("twospeed/core/drive.py",), 2.1),
    # model
    "parameters": Box("parameters", 1.6, 1.55, ("twospeed/model/parameters.py",)),
    "dofs": Box("dofs (topology)", 4.0, 1.55, ("twospeed/model/dofs.py",), 2.0),
    "laws": Box("laws (element laws)", 6.5, 1.55, ("twospeed/model/laws.py",), 2.2),
    "equations": Box("equations (+ oracle)", 9.1, 1.55, ("twospeed/model/equations.py",), 2.3),
    "eigen": Box("eigen", 11.4, 1.55, ("twospeed/model/eigen.py",), 1.3),
    "components": Box("components (engine, rotor)", 14.3, 1.55, ("twospeed/model/components.py",), 2.9),
}

#: The four data flows: (colour, legend text, the boxes each arrow joins, optionally with its bend).
FLOWS: tuple[tuple[str, str, tuple[tuple, ...]], ...] = (
    ("C0", "twospeed sweep / study: sweep() -> point_runner.sweep_loop -> core.kernels.integrate_point (the loop) "
           "-> metrics -> results -> plotting",
     (("user", "cli"), ("cli", "sweep"), ("sweep", "point_runner"), ("point_runner", "kernels"),
      ("point_runner", "metrics"), ("sweep", "results"), ("cli", "plotting"))),
    ("C2", "twospeed continue: frequency_response.continue_response -> continuation/ (Newton shooting, branches) "
           "-> core.shooting (RK4 map, tangent); attractors/ settles many starts at once in core.ensemble",
     (("cli", "frequency_response"), ("frequency_response", "continuation"), ("continuation", "shooting"),
      ("shooting", "kernels"), ("attractors", "ensemble"), ("ensemble", "kernels"))),
    ("C1", "twospeed run SCENARIO.toml: cosim.runner -> driver (stepped sweep, run-up) or system (master) "
           "-> cosim.fmu (fmpy) -> the FMU",
     (("toml", "scenario"), ("cli", "runner"), ("runner", "driver"), ("runner", "system"), ("driver", "fmu"),
      ("system", "fmu"), ("fmu", "bootstrap"))),
    ("C3", "an FMU call from any importer: fmi2DoStep -> fmu_bootstrap.c -> pythonfmu export -> fmu_src slave "
           "-> core.drive -> the same time-stepping loop",
     (("importer", "bootstrap"), ("bootstrap", "slave"), ("slave3", "slave"), ("slave", "drive"),
      ("drive", "kernels", 0.0))),
)

BOX_HEIGHT = 0.5
"""Height of a one-line box (data units); a two-line label gets 1.6 times that."""


def missing_paths() -> list[str]:
    """The repository paths the figure names that do not exist (an empty list when the figure is true)."""
    return [path for box in BOXES.values() for path in box.paths if not (ROOT / path).exists()]


def _height(box: Box) -> float:
    return BOX_HEIGHT * (1.6 if "\n" in box.label else 1.0)


def _edge_point(box: Box, toward: Box) -> tuple[float, float]:
    """Where the line from box's centre toward another box leaves box's rectangle."""
    dx, dy = toward.x - box.x, toward.y - box.y
    half_w, half_h = box.width / 2, _height(box) / 2
    scale = min(half_w / abs(dx) if dx else float("inf"), half_h / abs(dy) if dy else float("inf"))
    return box.x + dx * scale, box.y + dy * scale


def draw(path: Path = OUT) -> Path:
    """Draw the figure into path (PNG) and return it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import FancyArrowPatch, FancyBboxPatch, Rectangle

    fig, ax = plt.subplots(figsize=(16, 10), constrained_layout=True)
    ax.set_xlim(-0.2, 20.7)
    ax.set_ylim(-0.9, 12.1)
    ax.axis("off")
    for k, (name, what, lo, hi, (x0, x1), side) in enumerate(LAYERS):
        ax.add_patch(Rectangle((x0, lo), x1 - x0, hi - lo, facecolor=f"{0.97 - 0.025 * (k % 2):.3f}",
                               edgecolor="0.6", lw=0.8, zorder=0))
        ax.text(x0 + 0.1 if side == "left" else x1 - 0.1, hi - 0.06, f"{name}  ({what})", ha=side, va="top",
                fontsize=8.5, color="0.25", style="italic", zorder=1)
    ax.add_patch(Rectangle((16.05, 4.9), 4.45, 4.65, facecolor="#fdf6e8", edgecolor="0.6", lw=0.8, zorder=0))
    ax.text(16.15, 9.49, "FMU (dist/*.fmu, build_fmu.py)", ha="left", va="top", fontsize=8.5, color="0.25",
            style="italic")
    for box in BOXES.values():
        outside = not box.paths
        h = _height(box)
        ax.add_patch(FancyBboxPatch((box.x - box.width / 2, box.y - h / 2), box.width, h,
                                    boxstyle="round,pad=0.02,rounding_size=0.08", zorder=2,
                                    facecolor="#e8eef7" if outside else "white", edgecolor="0.35",
                                    linewidth=2.0 if box is BOXES["kernels"] else 0.9))
        ax.text(box.x, box.y, box.label, ha="center", va="center", fontsize=8, zorder=3,
                family="sans-serif" if outside else "monospace")
    for colour, _text, edges in FLOWS:
        for a, b, *bend in edges:
            start, end = _edge_point(BOXES[a], BOXES[b]), _edge_point(BOXES[b], BOXES[a])
            ax.add_patch(FancyArrowPatch(start, end, arrowstyle="-|>", mutation_scale=11, lw=1.5, color=colour,
                                         connectionstyle=f"arc3,rad={bend[0] if bend else 0.08}", zorder=4,
                                         shrinkA=1, shrinkB=1))
    for k, (colour, text, _edges) in enumerate(FLOWS):
        y = 0.55 - 0.36 * k
        ax.plot([0.1, 0.7], [y, y], color=colour, lw=2)
        ax.text(0.85, y, text, va="center", fontsize=8.5)
    ax.text(20.5, 0.55, "A layer imports only from itself and the layers below it\n(tests/test_layers.py); "
            "every layer reads model/.\nfmu_src/ uses the library's public names only.", ha="right", va="center",
            fontsize=8.5, color="0.25")
    ax.set_title("twospeed: layers, modules and the path of a call from the CLI, a scenario or an FMU call "
                 "down to the kernel", fontsize=11)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


if __name__ == "__main__":
    missing = missing_paths()
    if missing:
        raise SystemExit(f"the figure names paths that do not exist: {missing}")
    print(f"wrote {draw().relative_to(ROOT)}")
