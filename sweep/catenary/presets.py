"""Named catenary presets: the paper's catenary, the EN 50318 reference, the 2015 benchmark.

Every number that no source pins down is marked **[unverified]** in its preset's docstring
(project rule: such values live here, never deep in a solver). A scenario file starts from a
preset and overrides what it needs (`sweep.scenario.loader`).

Besides the design itself each preset has `PresetRules`: how to regenerate the droppers and
the pre-sag when a scenario changes the span lengths.

    PRESETS["paper"]()          -> CatenaryDesign
    PRESET_RULES["paper"]       -> PresetRules(dropper_layout=DropperLayoutRule(5.0, 10.0),
                                               presag_span_fraction=0.001)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from sweep.catenary.design import (
    CatenaryDesign,
    DropperProperties,
    SteadyArmProperties,
    SupportProperties,
    WireProperties,
    dropper_layout,
)


@dataclass(frozen=True)
class DropperLayoutRule:
    """Droppers ``end_distance_m`` from each support, the rest equally spaced at no more
    than ``max_spacing_m`` (`sweep.catenary.design.dropper_layout`)."""

    end_distance_m: float
    max_spacing_m: float

    def positions(self, span_m: float) -> tuple[float, ...]:
        """Dropper distances from the span's first support."""
        return dropper_layout(span_m, self.end_distance_m, self.max_spacing_m)


@dataclass(frozen=True)
class PresetRules:
    """What a preset does when a scenario changes its span lengths.

    dropper_layout : rule regenerating the droppers of every span; ``None`` means the preset
        has fixed positions, which are kept only for spans whose length equals a preset span
    presag_span_fraction : mid-span pre-sag as a fraction of the span; ``None`` means the
        preset's (uniform) mid-span pre-sag in metres is kept for every span
    """

    dropper_layout: DropperLayoutRule | None
    presag_span_fraction: float | None


# --- the paper (Song, Antunes, Pombo, Liu), Table 1 -------------------------------------------

PAPER_SPAN_PATTERN_M = (50.0, 55.0, 48.0, 52.0, 45.0, 55.0, 50.0, 42.0, 53.0, 50.0)
PAPER_DROPPER_RULE = DropperLayoutRule(end_distance_m=5.0, max_spacing_m=10.0)
PAPER_PRESAG_SPAN_FRACTION = 1.0e-3


def paper() -> CatenaryDesign:
    """The catenary of Song et al. (Table 1): simple catenary, 30 spans, 1500 m.

    Source: Y. Song, P. Antunes, J. Pombo, Z. Liu, "A methodology to study high-speed
    pantograph-catenary interaction with realistic contact wire irregularities", Table 1:
    contact wire RiM 120 at 27 kN, messenger Bz II 120 at 21 kN, droppers Bz II 10, dropper
    spacing 2-5 m at supports and at most 10 m in the field, spans 42-55 m, encumbrance 1.6 m,
    stagger +/-0.3 m, contact-wire height 5.3 m, steady arm 1.2 m / 0.85 kg.

    Our choices and [unverified] values (the paper does not give them):

    - span list: the paper gives only the range 42-55 m; the pattern
      50, 55, 48, 52, 45, 55, 50, 42, 53, 50 m repeated 3 times (30 spans, 1500 m) is ours;
    - droppers by rule: 5 m from each support, at most 10 m apart (``PAPER_DROPPER_RULE``);
    - messenger stagger equal to the contact-wire stagger (vertical droppers);
    - pre-sag span/1000 at mid-span [unverified: the paper gives none];
    - contact wire 1.08 kg/m [unverified, typical for 120 mm2 CuAg], EA 1.44e7 N [unverified];
    - messenger 1.07 kg/m [unverified, typical bronze 120 mm2], EA 1.2e7 N [unverified];
    - droppers 0.089 kg/m, EA 1.0e6 N [unverified]; clamps 0.165 kg (contact) and 0.195 kg
      (messenger) [unverified, taken from the 2015 benchmark];
    - steady-arm mass fraction carried by the wire 0.5, support mass 0 [unverified].

    The paper quotes a critical speed of 378.3 km/h (70 % of the wave speed), whereas
    sqrt(27000 / 1.08) * 0.7 * 3.6 = 398.4 km/h: the paper's wave speed uses another effective
    mass per length. We do not tune the mass to match.
    """
    spans = PAPER_SPAN_PATTERN_M * 3
    return CatenaryDesign(
        name="paper",
        span_lengths_m=spans,
        dropper_positions_m=tuple(PAPER_DROPPER_RULE.positions(s) for s in spans),
        encumbrance_m=1.6,
        contact_height_m=5.3,
        presag_mid_span_m=tuple(PAPER_PRESAG_SPAN_FRACTION * s for s in spans),
        stagger_m=0.3,
        messenger_stagger_m=0.3,
        contact=WireProperties(mass_per_length_kg_m=1.08, axial_stiffness_N=1.44e7, tension_N=27_000.0),
        messenger=WireProperties(mass_per_length_kg_m=1.07, axial_stiffness_N=1.2e7, tension_N=21_000.0),
        dropper=DropperProperties(
            mass_per_length_kg_m=0.089,
            clamp_mass_contact_kg=0.165,
            clamp_mass_messenger_kg=0.195,
            axial_stiffness_N=1.0e6,
        ),
        steady_arm=SteadyArmProperties(length_m=1.2, mass_kg=0.85),
        support=SupportProperties(mass_kg=0.0),
        tensioned_end="start",
        source="Song, Antunes, Pombo, Liu: TCUD with realistic contact wire irregularities, Table 1",
    )


# --- EN 50318:2002 reference model --------------------------------------------------------------

EN50318_DROPPERS_M = (5.0, 10.5, 17.0, 23.5, 30.0, 36.5, 43.0, 49.5, 55.0)


def en50318() -> CatenaryDesign:
    """EN 50318:2002 reference catenary as widely reproduced: 10 spans of 60 m.

    Source: EN 50318:2002 reference model as summarised in the literature (the standard itself
    was not checked). All values are [unverified]: 10 spans of 60 m, encumbrance 1.2 m,
    9 droppers at 5.0, 10.5, 17.0, 23.5, 30.0, 36.5, 43.0, 49.5, 55.0 m in every span, contact
    wire 1.35 kg/m at 20 kN, messenger 1.07 kg/m at 16 kN, droppers 1e5 N/m (tension only).

    Further [unverified] choices (the summary gives none): EA 1.8e7 N (contact) and 1.2e7 N
    (messenger); dropper mass 0 kg/m and clamps 0 kg; no pre-sag; contact height 5.3 m;
    stagger 0.2 m with the messenger at the same stagger (vertical droppers); steady arm 1.0 m,
    1.0 kg, half carried by the wire; support mass 0.

    The droppers are fixed positions, not a rule: a scenario with other span lengths must give
    ``dropper_positions_m`` or ``dropper_layout``.

    Validation (`pantosweep validate en50318`): the dynamic choices the summary does not pin
    down (damping, steady-arm stiffness, supports, analysis section, run) are in
    ``EN50318_DYNAMICS`` below, each with its reason; the static force is
    ``sweep.pantograph.presets.EN50318_STATIC_FORCE_N``. The dropper and clamp masses of 0 kg
    and the steady arm of 1.0 kg half on the wire are kept as they are (docs/en50318.md).
    """
    n_spans = 10
    return CatenaryDesign(
        name="en50318",
        span_lengths_m=(60.0,) * n_spans,
        dropper_positions_m=(EN50318_DROPPERS_M,) * n_spans,
        encumbrance_m=1.2,
        contact_height_m=5.3,
        presag_mid_span_m=(0.0,) * n_spans,
        stagger_m=0.2,
        messenger_stagger_m=0.2,
        contact=WireProperties(mass_per_length_kg_m=1.35, axial_stiffness_N=1.8e7, tension_N=20_000.0),
        messenger=WireProperties(mass_per_length_kg_m=1.07, axial_stiffness_N=1.2e7, tension_N=16_000.0),
        dropper=DropperProperties(
            mass_per_length_kg_m=0.0,
            clamp_mass_contact_kg=0.0,
            clamp_mass_messenger_kg=0.0,
            stiffness_N_m=1.0e5,
        ),
        steady_arm=SteadyArmProperties(length_m=1.0, mass_kg=1.0),
        support=SupportProperties(mass_kg=0.0),
        tensioned_end="start",
        source="EN 50318:2002 reference model, as widely reproduced [unverified]",
    )


# --- 2015 pantograph-catenary benchmark ---------------------------------------------------------

BENCHMARK2015_DROPPER_RULE = DropperLayoutRule(end_distance_m=4.5, max_spacing_m=5.75)


def benchmark2015() -> CatenaryDesign:
    """A catenary like the 2015 pantograph-catenary benchmark: 10 spans of 55 m.

    Source: S. Bruni et al., "The results of the pantograph-catenary interaction benchmark",
    Veh. Syst. Dyn. 53 (2015) 412-435, as summarised (not checked against the paper). All
    values are [unverified]: 55 m spans, encumbrance 1.2 m, 9 droppers (4.5 m from the support
    then every 5.75 m, i.e. 4.5 ... 50.5 m), pre-sag 55 mm, contact wire 1.35 kg/m at 22 kN,
    messenger 1.08 kg/m at 16 kN, dropper EA 2e5 N, 0.117 kg/m, clamps 0.165 kg (contact) and
    0.195 kg (messenger).

    Further [unverified] choices: 10 spans; EA 1.8e7 N (contact) and 1.2e7 N (messenger);
    stagger 0.2 m with the messenger at the same stagger (vertical droppers); contact height
    5.3 m; steady arm 1.0 m, 1.0 kg, half carried by the wire; support mass 0.

    The dropper rule (4.5 m from each support, at most 5.75 m apart) reproduces the 9 droppers
    on a 55 m span exactly; the pre-sag stays 55 mm when spans change.

    Validation runs (`pantosweep validate benchmark2015`): dynamic choices in
    ``BENCHMARK2015_DYNAMICS`` below.
    """
    n_spans = 10
    spans = (55.0,) * n_spans
    return CatenaryDesign(
        name="benchmark2015",
        span_lengths_m=spans,
        dropper_positions_m=tuple(BENCHMARK2015_DROPPER_RULE.positions(s) for s in spans),
        encumbrance_m=1.2,
        contact_height_m=5.3,
        presag_mid_span_m=(0.055,) * n_spans,
        stagger_m=0.2,
        messenger_stagger_m=0.2,
        contact=WireProperties(mass_per_length_kg_m=1.35, axial_stiffness_N=1.8e7, tension_N=22_000.0),
        messenger=WireProperties(mass_per_length_kg_m=1.08, axial_stiffness_N=1.2e7, tension_N=16_000.0),
        dropper=DropperProperties(
            mass_per_length_kg_m=0.117,
            clamp_mass_contact_kg=0.165,
            clamp_mass_messenger_kg=0.195,
            axial_stiffness_N=2.0e5,
        ),
        steady_arm=SteadyArmProperties(length_m=1.0, mass_kg=1.0),
        support=SupportProperties(mass_kg=0.0),
        tensioned_end="start",
        source="Bruni et al., pantograph-catenary interaction benchmark, VSD 53 (2015) [unverified]",
    )


# --- registry -----------------------------------------------------------------------------------

PRESETS: dict[str, Callable[[], CatenaryDesign]] = {
    "paper": paper,
    "en50318": en50318,
    "benchmark2015": benchmark2015,
}

PRESET_RULES: dict[str, PresetRules] = {
    "paper": PresetRules(dropper_layout=PAPER_DROPPER_RULE, presag_span_fraction=PAPER_PRESAG_SPAN_FRACTION),
    "en50318": PresetRules(dropper_layout=None, presag_span_fraction=None),
    "benchmark2015": PresetRules(dropper_layout=BENCHMARK2015_DROPPER_RULE, presag_span_fraction=None),
}


# --- dynamic choices of the reference models (EN 50318 validation, docs/en50318.md) -----------


@dataclass(frozen=True)
class ReferenceDynamics:
    """What a reference model's dynamic run needs beyond its `CatenaryDesign`.

    These are the parameters the published summaries of the reference models do not pin
    down (docs/model.md#reference-models). Each preset below states the reason for every value. They are chosen
    from physics or from the nearest published model, **never fitted** to land inside the
    acceptance ranges (docs/en50318.md, docs/sensitivity.md show how the results move with
    them).

    rayleigh_alpha_1_s, rayleigh_beta_s : catenary damping ``C = alpha M + beta K0``
    contact_stiffness_N_m : penalty stiffness K_s
    steady_arm_stiffness : vertical spring at each registration point, in N/m, or
        ``"geometric"``: ``|F_y| / L`` from the static state, ``F_y`` the lateral (stagger)
        pull of the contact wire on the arm and ``L`` the arm length (see
        `sweep.validation.models.steady_arm_stiffness_N_m`)
    analysis_spans : (first, last) span index (0-based, inclusive) of the analysis section
    run_margin_m : the pantograph runs over the whole tension section, starting and ending
        this far from the anchors (the solver needs a start strictly inside the wire)
    """

    rayleigh_alpha_1_s: float
    rayleigh_beta_s: float
    contact_stiffness_N_m: float
    steady_arm_stiffness: float | str
    analysis_spans: tuple[int, int]
    run_margin_m: float = 1.0


EN50318_DYNAMICS = ReferenceDynamics(
    rayleigh_alpha_1_s=0.0125,
    rayleigh_beta_s=1.0e-4,
    contact_stiffness_N_m=50_000.0,
    steady_arm_stiffness="geometric",
    analysis_spans=(4, 5),
    run_margin_m=1.0,
)
"""EN 50318:2002 reference model, dynamic choices (the summary pins only K_s = 50 000 N/m):

- damping: Rayleigh alpha = 0.0125 1/s, beta = 1e-4 s [unverified], the values of the 2015
  benchmark's catenary, whose wires (1.35 / 1.07-1.08 kg/m) and tensions (20-22 / 16 kN)
  are those of this model: the nearest published damping of the same class of simple
  catenary. It is light: about 0.1 % of critical at 1 Hz (alpha) rising to 0.3 % at 10 Hz
  and 0.6 % at 20 Hz (beta);
- steady arm: a hinged arm held in tension by the wire's lateral (stagger) pull F_y; lifting
  its end by dz tilts it by dz / L, so the pull gets a vertical component F_y dz / L: a
  vertical stiffness F_y / L ("geometric"), 266.7 N/m here (F_y = 20 kN x 0.8 / 60 =
  266.7 N, L = 1.0 m). Its weight's moment does not change to first order. The mass share
  on the wire (0.5 kg of 1 kg) is the design's;
- messenger supports: rigid vertically and laterally (a cantilever is orders of magnitude
  stiffer than the wire's 2-4 kN/m at a support), so their mass plays no part (0 kg);
- analysis section: spans 5 and 6 (240-360 m), the two central spans of ten ("central spans
  evaluated"), with the steady arms at 240, 300 and 360 m for the uplift;
- run: the whole section, 1 m to 599 m (the pantograph starts statically pressed, 1 m from
  the anchor), as the standard's 10-span model is run from one end.
"""

BENCHMARK2015_DYNAMICS = ReferenceDynamics(
    rayleigh_alpha_1_s=0.0125,
    rayleigh_beta_s=1.0e-4,
    contact_stiffness_N_m=50_000.0,
    steady_arm_stiffness="geometric",
    analysis_spans=(4, 5),
    run_margin_m=1.0,
)
"""2015 benchmark-like model, dynamic choices: Rayleigh alpha = 0.0125 1/s and beta = 1e-4 s
as summarised (docs/model.md#2015-benchmark-like-model) [unverified]; K_s = 50 000 N/m [unverified, the common value];
steady arm "geometric" as for EN 50318 (22 kN x 0.8 / 55 m / 1.0 m = 320 N/m); analysis
over the two central spans 5 and 6 (220-330 m) [unverified: our choice, as for EN 50318];
run over the whole section (1 m to 549 m)."""

REFERENCE_DYNAMICS: dict[str, ReferenceDynamics] = {
    "en50318": EN50318_DYNAMICS,
    "benchmark2015": BENCHMARK2015_DYNAMICS,
}
