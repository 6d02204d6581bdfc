"""The seed paper's claims table: its checkable statements (abstract, sections 3.1-3.3, conclusions) judged on
our study tables.

Each :class:`~twospeed.analysis.claim_relations.Claim` restates one sentence
of the paper with its figure, omega_h range, study, metric and relation, and
names what decides its verdict (:data:`DECIDES`). Where a sentence can fairly
be read two ways the claim carries the other reading
(:class:`~twospeed.analysis.claim_relations.Reading`), and the table shows
both verdicts. :func:`claims_table` judges every claim under every reading
(:func:`~twospeed.analysis.claim_relations.judge`); nothing here is a result.
The relations and their noise floor: :mod:`twospeed.analysis.claim_relations`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

from .claim_relations import VERDICTS, Claim, ClaimResult, Reading, evaluate, judge

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["PAPER_CLAIMS", "DECIDES", "claim", "claims_table", "Claim", "ClaimResult", "Reading", "evaluate",
           "judge", "VERDICTS"]

DECIDES: dict[str, str] = {
    "module scaling": "omega_h is normalised by each module's own omega_n, and how the modes move with m depends "
                      "on the tooth-stiffness method, face width and gear-body inertias, which the paper does not "
                      "give (docs/model.md chooses ISO 6336 stiffness, 30 mm, solid disks)",
    "clutch line": "the shaft stiffnesses, clutch inertias and K_c, which the paper does not give: with ours the "
                   "clutch mode sits at 0.037 omega_n, far below every mesh excitation, so K_c hardly reaches the "
                   "meshes (the next column evaluates the stiffer clutch line of section 3.3)",
    "backlash": "the backlash and STE amplitudes (not given in the paper) set where contact is lost and where the "
                "curves jump",
    "windup statics": "as an angle the windup's mean is the clutch torque over K_c, which the module does not "
                      "change (same torques), and only its small oscillating part depends on the module; as a "
                      "length on the line of action (R_b2 times the angle) every part grows with R_b2, i.e. with m",
    "chaos test": "our classification of the standard set's up sweep (largest Lyapunov exponent, repetition of "
                  "the Poincare section, section 4); the paper gives no criterion",
    "branch": "which branch each sweep follows (the jumps); up and down coincide where one branch is stable",
    "superharmonics": "the superharmonic resonances below omega_h 0.2, whose wiggles set the sign of each step",
    "noise floor": "the variation is smaller than what the step, the transient and the record window change by "
                   "themselves (1 %, section 7), so no trend can be told from it",
    "self-contradiction": "the paper says the opposite elsewhere (abstract against conclusions), so at most one "
                          "of the two rows can be reproduced",
}
"""What decides a verdict: a parameter the paper does not give, a reading, the clutch line (the claims'
``decides`` tags)."""

_GEOMETRY, _CLUTCH_LINE, _BACKLASH, _WINDUP, _CHAOS = ("module scaling", "clutch line", "backlash",
                                                       "windup statics", "chaos test")
_ACROSS = Reading("across the range", on_branch=False)
_BAND_PEAK = Reading("peak over the band", kind="peak_with_parameter")


def _m(*mm: float) -> tuple[str, ...]:
    return tuple(f"m = {m:g} mm" for m in mm)


def _at_jump(band: tuple[float, float]) -> Reading:
    return Reading(f"peak at the model's jump in {band[0]:g}-{band[1]:g}", omega_h=band, at_model_jump=True)


PAPER_CLAIMS: tuple[Claim, ...] = (
    # ---- section 3.1: module, pair 1 (Figs. 3-5)
    Claim("f3_rise", "3", "Up sweep, 0.59-0.94: RMS DTE of pair 1 rises with omega_h (linearly)", "module",
          "rms_dte1_um", (0.59, 0.94), "trend", +1, decides=_BACKLASH, on_branch=True, readings=(_ACROSS,)),
    Claim("f3_small_m", "3", "Up sweep, 0.59-0.94: the smaller the module, the larger the RMS DTE of pair 1",
          "module", "rms_dte1_um", (0.59, 0.94), "with_parameter", -1, decides=_GEOMETRY),
    Claim("f3_hi1", "3", "Up sweep, 0.98-1.16: RMS DTE of pair 1 not affected by the module", "module",
          "rms_dte1_um", (0.98, 1.16), "insensitive", decides=_GEOMETRY),
    Claim("f3_hi2", "3", "Up sweep, 1.47-2.5: RMS DTE of pair 1 not affected by the module", "module",
          "rms_dte1_um", (1.47, 2.5), "insensitive", decides=_GEOMETRY),
    Claim("f3_down_low", "3", "Low band (0.1-0.94): RMS DTE of pair 1 larger on the down sweep than on the up sweep",
          "module", "rms_dte1_um", (0.1, 0.94), "down_vs_up", +1, decides="branch"),
    Claim("f3_down_hi", "3", "High band (1.47-2.5): down sweep's RMS DTE of pair 1 consistent with the up sweep's",
          "module", "rms_dte1_um", (1.47, 2.5), "agrees", decides="branch"),
    Claim("f4_jumps", "4", "Up sweep, 0.1-0.59: ODTE of pair 1 jumps", "module", "odte1_um", (0.1, 0.59), "jumps",
          decides=_BACKLASH),
    Claim("f4_jump_size", "4", "Up sweep, 0.1-0.59: the smaller the module, the more obvious the jump of ODTE1",
          "module", "odte1_um", (0.1, 0.59), "jump_size_with_parameter", -1, decides=_BACKLASH),
    Claim("f4_small_m", "4", "Up sweep, 0.59-0.94: the smaller the module, the larger the ODTE of pair 1", "module",
          "odte1_um", (0.59, 0.94), "with_parameter", -1, decides=_GEOMETRY),
    Claim("f4_hi", "4", "Up sweep, high band (1.47-2.5): the module has little effect on ODTE of pair 1", "module",
          "odte1_um", (1.47, 2.5), "insensitive", decides=_GEOMETRY),
    Claim("f5_low", "5", "Up sweep, 0.1-0.11: Kv of pair 1 falls", "module", "kv1", (0.1, 0.11), "trend", -1,
          decides="superharmonics"),
    Claim("f5_mid", "5", "Up sweep, 0.59-0.98: a larger module gives a larger Kv of pair 1", "module", "kv1",
          (0.59, 0.98), "with_parameter", +1, decides=_GEOMETRY),
    Claim("f5_peak_at", "5", "Up sweep, 0.59-0.98: the larger the module, the higher the omega_h of the Kv1 peak",
          "module", "kv1", (0.59, 0.98), "peak_location_with_parameter", +1, decides=_GEOMETRY),
    Claim("f5_hi", "5", "Up sweep, 0.98-2.03: a larger module gives a larger Kv of pair 1", "module", "kv1",
          (0.98, 2.03), "with_parameter", +1, decides=_GEOMETRY),
    Claim("f5_top", "5", "Up sweep, 2.03-2.5: the module has little effect on Kv of pair 1", "module", "kv1",
          (2.03, 2.5), "insensitive", decides=_GEOMETRY),
    # ---- module, pair 2 (Figs. 6-8)
    Claim("f6_jumps", "6", "Up sweep, 0.32-1.05: RMS DTE of pair 2 jumps", "module", "rms_dte2_um", (0.32, 1.05),
          "jumps", decides=_BACKLASH),
    Claim("f6_peak", "6", "Up sweep, 0.32-1.05: the module's influence on the peak RMS DTE of pair 2 is not obvious",
          "module", "rms_dte2_um", (0.32, 1.05), "peak_insensitive", decides=_GEOMETRY),
    Claim("f6_hi", "6", "Up sweep, mid-to-high band (1.05-2.5): the larger the module, the smaller RMS DTE of pair 2",
          "module", "rms_dte2_um", (1.05, 2.5), "with_parameter", -1, decides=_GEOMETRY),
    Claim("f7_jumps", "7", "Up sweep, 0.32-1.01: ODTE of pair 2 jumps", "module", "odte2_um", (0.32, 1.01), "jumps",
          decides=_BACKLASH),
    Claim("f7_hi", "7", "Up sweep, high band (1.01-2.5): the module's effect on ODTE of pair 2 is negligible",
          "module", "odte2_um", (1.01, 2.5), "insensitive", decides=_GEOMETRY),
    Claim("f8_low", "8", "Up sweep, 0.1-0.11: Kv of pair 2 falls", "module", "kv2", (0.1, 0.11), "trend", -1,
          decides="superharmonics"),
    Claim("f8_low_peak", "8", "Up sweep, 0.31-0.44: a larger module gives a larger peak Kv of pair 2", "module",
          "kv2", (0.31, 0.44), "peak_with_parameter", +1, decides=_GEOMETRY),
    Claim("f8_mid", "8", "Up sweep, 0.7-1.08: a larger module gives a larger peak Kv of pair 2", "module", "kv2",
          (0.7, 1.08), "peak_with_parameter", +1, decides=_GEOMETRY),
    Claim("f8_hi", "8", "Up sweep, 1.08-2.5: a larger module gives a larger Kv of pair 2", "module", "kv2",
          (1.08, 2.5), "with_parameter", +1, decides=_GEOMETRY),
    # ---- section 3.2: the clutch windup (Figs. 9-10; settled response)
    Claim("f9_fall", "9", "Up sweep, 0.1-0.48: RMS windup falls with omega_h", "module", "settled_rms_windup_mrad",
          (0.1, 0.48), "trend", -1, decides="noise floor"),
    Claim("f9_m", "9", "Up sweep, 0.1-2.5: the larger the module, the larger the RMS windup", "module",
          "settled_rms_windup_mrad", (0.1, 2.5), "with_parameter", +1, decides=_WINDUP),
    Claim("f9_fluct", "9", "Up sweep: the larger the module, the more the RMS windup fluctuates with omega_h",
          "module", "settled_rms_windup_mrad", (0.1, 2.5), "fluctuation_with_parameter", +1, decides=_WINDUP),
    Claim("f9_down", "9", "Down sweep: the module has the same effect on the RMS windup (larger m, larger windup)",
          "module", "settled_rms_windup_mrad", (0.1, 2.5), "with_parameter", +1, direction="down", decides=_WINDUP),
    Claim("f10_fall", "10", "Up sweep, 0.1-0.44: oscillating windup falls with omega_h", "module",
          "settled_osc_windup_mrad", (0.1, 0.44), "trend", -1, decides="superharmonics"),
    Claim("f10_jumps", "10", "Up sweep, 0.45-1.41: for m = 5 and 6 the oscillating windup jumps", "module",
          "settled_osc_windup_mrad", (0.45, 1.41), "jumps", variants=_m(5, 6), decides=_BACKLASH),
    Claim("f10_hi", "10", "Up sweep, omega_h >= 1.82: the module has little influence on the oscillating windup",
          "module", "settled_osc_windup_mrad", (1.82, 2.5), "insensitive", decides=_WINDUP),
    # ---- section 3.3: clutch stiffness, pair 1 (Figs. 11-13)
    Claim("f11_low", "11", "Up sweep, 0.1-0.28: K_c has no obvious influence on RMS DTE of pair 1",
          "clutch_stiffness", "rms_dte1_um", (0.1, 0.28), "insensitive", decides=_CLUTCH_LINE),
    Claim("f11_peak", "11", "Up sweep, 0.55-0.88: the larger K_c, the smaller the peak RMS DTE of pair 1",
          "clutch_stiffness", "rms_dte1_um", (0.55, 0.88), "peak_with_parameter", -1, decides=_CLUTCH_LINE),
    Claim("f11_peak2", "11", "Up sweep, 1.07-1.46: the larger K_c, the smaller the peak RMS DTE of pair 1",
          "clutch_stiffness", "rms_dte1_um", (1.07, 1.46), "peak_with_parameter", -1, decides=_CLUTCH_LINE),
    Claim("f12_jump", "12", "Up sweep, 0.58-0.88: ODTE of pair 1 jumps", "clutch_stiffness", "odte1_um",
          (0.58, 0.88), "jumps", decides=_BACKLASH),
    Claim("f12_085", "12", "At the jump near omega_h = 0.85: the larger K_c, the smaller the ODTE peak of pair 1",
          "clutch_stiffness", "odte1_um", (0.8, 0.9), "peak_with_parameter", -1, decides=_CLUTCH_LINE,
          reading="peak at the paper's 0.85", readings=(_at_jump((0.58, 0.88)),)),
    Claim("f13_low", "13", "Up sweep, low band (0.1-0.59): a smaller K_c gives a smaller maximum Kv of pair 1",
          "clutch_stiffness", "kv1", (0.1, 0.59), "with_parameter", +1, decides=_CLUTCH_LINE, readings=(_BAND_PEAK,)),
    Claim("f13_087", "13", "At the jump near omega_h = 0.87: the larger K_c, the larger the Kv peak of pair 1",
          "clutch_stiffness", "kv1", (0.82, 0.92), "peak_with_parameter", +1, decides=_CLUTCH_LINE,
          reading="peak at the paper's 0.87", readings=(_at_jump((0.58, 0.92)),)),
    Claim("f13_chaos", "13", "0.99-2: the response is chaotic", "standard", "kind", (0.99, 2.0), "non_periodic",
          decides=_CHAOS),
    Claim("f13_mid", "13", "Up sweep, 0.99-2: the larger K_c, the larger Kv of pair 1", "clutch_stiffness", "kv1",
          (0.99, 2.0), "with_parameter", +1, decides=_CLUTCH_LINE),
    Claim("f13_hi", "13", "Up sweep, high band (2-2.5): Kv of pair 1 not affected by K_c", "clutch_stiffness", "kv1",
          (2.0, 2.5), "insensitive", decides=_CLUTCH_LINE),
    # ---- clutch stiffness, pair 2 (Figs. 14-16)
    Claim("f14_jumps", "14", "Up sweep, 0.4-0.8 (at 0.44 and 0.65-0.80): RMS DTE of pair 2 jumps", "clutch_stiffness",
          "rms_dte2_um", (0.4, 0.8), "jumps", decides=_BACKLASH),
    Claim("f14_hi", "14", "High band (1.5-2.5): with K_c x 0.1 the RMS DTE of pair 2 fluctuates less",
          "clutch_stiffness", "rms_dte2_um", (1.5, 2.5), "fluctuation_with_parameter", +1, decides=_CLUTCH_LINE),
    Claim("f15_044", "15", "Near omega_h = 0.44: ODTE of pair 2 jumps", "clutch_stiffness", "odte2_um", (0.38, 0.5),
          "jumps", decides=_BACKLASH),
    Claim("f15_peak", "15", "Near omega_h = 0.44: the ODTE peak of pair 2 is highest with K_c x 1 (x 0.1, 5, 10 "
          "suppress it)", "clutch_stiffness", "odte2_um", (0.38, 0.5), "highest_peak", leader="K_c x 1",
          decides=_CLUTCH_LINE),
    Claim("f15_mid", "15", "0.61-1.5: K_c x 5 and x 10 reduce the ODTE of pair 2 (larger K_c, smaller ODTE)",
          "clutch_stiffness", "odte2_um", (0.61, 1.5), "with_parameter", -1, decides=_CLUTCH_LINE),
    Claim("f16_low", "16", "Up sweep, low band (0.1-0.59): a smaller K_c gives a smaller maximum Kv of pair 2",
          "clutch_stiffness", "kv2", (0.1, 0.59), "with_parameter", +1, decides=_CLUTCH_LINE, readings=(_BAND_PEAK,)),
    Claim("f16_045", "16", "At the jump near omega_h = 0.45: a smaller K_c gives a smaller Kv peak of pair 2",
          "clutch_stiffness", "kv2", (0.4, 0.5), "peak_with_parameter", +1, decides=_CLUTCH_LINE,
          reading="peak at the paper's 0.45", readings=(_at_jump((0.38, 0.5)),)),
    Claim("f16_chaos", "16", "0.72-1.13: the response is chaotic", "standard", "kind", (0.72, 1.13), "non_periodic",
          decides=_CHAOS),
    Claim("f16_mid", "16", "Up sweep, 0.72-1.13: the larger K_c, the larger Kv of pair 2", "clutch_stiffness",
          "kv2", (0.72, 1.13), "with_parameter", +1, decides=_CLUTCH_LINE),
    Claim("f16_hi", "16", "Up sweep, high band (1.5-2.5): Kv of pair 2 not affected by K_c", "clutch_stiffness",
          "kv2", (1.5, 2.5), "insensitive", decides=_CLUTCH_LINE),
    # ---- abstract and conclusions
    Claim("abs1_kv", "abstract", "Lower band (omega_h <= 1): the dynamic load grows with the module (pair 1 Kv; "
          "conclusion 1 says it falls)", "module", "kv1", (0.1, 1.0), "with_parameter", +1,
          decides="self-contradiction"),
    Claim("abs3_dte", "abstract", "Low and middle band (0.1-1.5): the DTE grows with K_c (ODTE, pair 1; conclusion 3 "
          "says it falls)", "clutch_stiffness", "odte1_um", (0.1, 1.5), "with_parameter", +1,
          decides="self-contradiction"),
    Claim("c1_dte", "concl. 1", "omega_h <= 1: a larger module gives a smaller DTE (pair 1)", "module",
          "rms_dte1_um", (0.1, 1.0), "with_parameter", -1, decides=_GEOMETRY),
    Claim("c1_kv_low", "concl. 1", "omega_h <= 1: a larger module gives a smaller Kv (pair 1)", "module", "kv1",
          (0.1, 1.0), "with_parameter", -1, decides=_GEOMETRY),
    Claim("c1_kv_mid", "concl. 1", "1 <= omega_h <= 2: a smaller module gives a smaller Kv (pair 1)", "module", "kv1",
          (1.0, 2.0), "with_parameter", +1, decides=_GEOMETRY),
    Claim("c1_hi", "concl. 1", "omega_h >= 2: DTE and Kv hardly affected by the module (pair 1 Kv)", "module", "kv1",
          (2.0, 2.5), "insensitive", decides=_GEOMETRY),
    Claim("c2_windup", "concl. 2", "The windup grows with the gear module (choose a small module)", "module",
          "settled_rms_windup_mrad", (0.1, 2.5), "with_parameter", +1, decides=_WINDUP),
    Claim("c2_osc", "concl. 2", "The oscillating windup grows with the gear module", "module",
          "settled_osc_windup_mrad", (0.1, 2.5), "with_parameter", +1, decides=_WINDUP, readings=(_BAND_PEAK,)),
    Claim("c3_dte", "concl. 3", "Low and middle band (0.1-1.5): a larger K_c gives a smaller DTE (ODTE, pair 1)",
          "clutch_stiffness", "odte1_um", (0.1, 1.5), "with_parameter", -1, decides=_CLUTCH_LINE),
    Claim("c3_hi", "concl. 3", "High band (1.5-2.5): K_c has little effect (ODTE, pair 1)", "clutch_stiffness",
          "odte1_um", (1.5, 2.5), "insensitive", decides=_CLUTCH_LINE),
    Claim("c3_kv", "concl. 3", "A lower Kv needs a K_c that is not too high (Kv of pair 1 grows with K_c)",
          "clutch_stiffness", "kv1", (0.1, 2.5), "with_parameter", +1, decides=_CLUTCH_LINE),
)
"""Every checkable statement of the paper's abstract, sections 3.1-3.3 and conclusions, in figure order."""


def claim(key: str) -> Claim:
    """The paper's claim with this key."""
    for c in PAPER_CLAIMS:
        if c.key == key:
            return c
    raise KeyError(f"claim key = {key!r} is not a claim of the paper; allowed: "
                   f"{', '.join(c.key for c in PAPER_CLAIMS)}")


def claims_table(tables: Mapping[str, pd.DataFrame], parameter: Mapping[str, Mapping[str, float]], *,
                 classification: pd.DataFrame | None = None,
                 claims: Sequence[Claim] = PAPER_CLAIMS) -> pd.DataFrame:
    """Every claim under every reading: one row per (claim, reading), ``reading_index`` 0 for the claim's own.

    ``tables`` and ``parameter`` map a study ("module", "clutch_stiffness") to its table and to its variants'
    parameter values; the "standard" claims (chaos) read ``classification`` (the bifurcation diagram's kind)
    beside the module table.
    """
    import pandas as pd

    rows = []
    for c in claims:
        study = "module" if c.study == "standard" else c.study
        if study not in tables:
            raise ValueError(f"claim {c.key!r} needs the {study!r} study; tables has {sorted(tables)}")
        for i, res in enumerate(judge(c, tables[study], parameter[study], classification=classification)):
            rows.append({**res.row(), "reading_index": i})
    return pd.DataFrame(rows)
