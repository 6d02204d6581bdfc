"""Every state a periodically forced model can settle in at one parameter value, and across the parameter.

A sweep, and a continuation seeded from it, meet only the attractors its history leads to. The atlas
settles an *ensemble* of starts at each parameter value (:func:`atlas_point`): the start from rest, the
states the up and down sweeps reach there, the continuation's unstable orbits perturbed along their
unstable directions, and ``states`` starts drawn uniformly in a documented box (for the transmission: the
mesh deflections within +-3 x 50 um of the static state, their rates within that times omega_n, shafts and
clutch static). Each start ends

- **periodic**, with its period multiple k: captured by a stable orbit of the k-period map that Newton
  found (:func:`twospeed.analysis.continuation.solve_orbit`, exact Jacobians; all multipliers inside the
  unit circle) and whose monodromy predicts the start's deviation over the test horizon (:mod:`.settle`):
  decided after about 50 excitation periods instead of the 10,000-25,000 mesh periods the drive-line mode
  needs to decay;
- **chaotic**: not captured within the budget (6 decay times of the least damped linear mode: 6.6 s
  simulated for the standard set), largest Lyapunov exponent of its cloud above the tolerance (half
  that mode's decay rate: 0.45 1/s);
- **quasi_periodic**: exponent zero within that tolerance and a cloud that does not contract;
- **unresolved**, with the reason (blew up, or still contracting without a periodic orbit Newton finds).

Duplicates are removed (periodic orbits by their Poincare points in every phase, clouds by their set
distance); each attractor gets the share of the box starts that reached it, with a Clopper-Pearson 95 %
interval, and the sweep's metric columns. :func:`match_families` follows the attractors across the
parameter and names how each family is born and dies; :func:`design_chart` and :func:`danger_bands` give the
worst attainable response per omega_h and the ranges where it is clearly above the main branch.

Modules: :mod:`.settings`, :mod:`.models` (what the atlas needs of a model, its ensemble integration among it: the
transmission on the compiled ensemble kernel, the backlash oscillator), :mod:`.settle` (where each start settles),
:mod:`.point` (one parameter value), :mod:`.copies` (one response found in several phases), :mod:`.families`,
:mod:`.design`, :mod:`.results` (tables and files), :mod:`.seeds` (seeds of the continuation). The run over
omega_h with its starts from the sweeps and the continuation, workers and checkpoint is
:mod:`twospeed.analysis.atlas`.
"""

from .copies import COPY_TOL, phase_copies
from .design import DESIGN_METRICS, DangerBand, danger_bands, design_chart
from .families import TRANSITIONS, Family, match_families
from .models import MESH_COORDINATES, PAIR34_COORDINATES, AtlasModel, OscillatorAtlas, TransmissionAtlas
from .point import ATTRACTOR_KINDS, AtlasPoint, Attractor, atlas_point, box_part, box_starts, point_of
from .results import AtlasResult, danger_band_lines, read_danger_band
from .seeds import DEFAULT_SEED_GRID_STEP, attractor_seeds, default_seed_grid
from .settings import CONFIDENCE_LEVEL, AttractorSettings
from .settle import Settled

__all__ = [
    "AttractorSettings",
    "CONFIDENCE_LEVEL",
    "AtlasModel",
    "TransmissionAtlas",
    "OscillatorAtlas",
    "MESH_COORDINATES",
    "PAIR34_COORDINATES",
    "phase_copies",
    "COPY_TOL",
    "ATTRACTOR_KINDS",
    "Attractor",
    "AtlasPoint",
    "atlas_point",
    "box_part",
    "point_of",
    "Settled",
    "box_starts",
    "Family",
    "TRANSITIONS",
    "match_families",
    "DESIGN_METRICS",
    "DangerBand",
    "design_chart",
    "danger_bands",
    "AtlasResult",
    "read_danger_band",
    "danger_band_lines",
    "attractor_seeds",
    "default_seed_grid",
    "DEFAULT_SEED_GRID_STEP",
]
