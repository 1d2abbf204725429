"""Named pantograph models with their sources. Every value that is not in the cited
source is marked [unverified] (docs/model.md#pantograph-models)."""

from __future__ import annotations

from sweep.pantograph.model import Pantograph


def faiveley_cx() -> Pantograph:
    """Faiveley CX two-mass model, paper Table 2 (Song et al., §4).

    m1 = 5 kg (head), m2 = 18.98 kg (frame), k1 = 6000 N/m (head suspension),
    k2 = 0.5 N/m (frame), f_up = 70 N, k_p1 = k_p2 = 0.006 N s^2/m^2.
    The paper gives c_m = 5 and c_d = 350 N s/m without placing them. Reading chosen
    here [unverified]: c_m = 5 N s/m head-to-frame (in parallel with k1), c_d = 350 N s/m
    frame-to-car-body (in parallel with k2) -- the small damper on the light, stiff head
    suspension and the large one on the soft frame, as in the EN 50318 model (c1 = 10,
    c2 = 90). Static force 70 + 2*0.006*(300/3.6)^2 = 153.3 N at 300 km/h.
    """
    return Pantograph(
        name="faiveley_cx",
        mass_kg=(5.0, 18.98),
        stiffness_N_m=(6000.0, 0.5),
        damping_Ns_m=(5.0, 350.0),
        uplift_N=70.0,
        aero_Ns2_m2=(0.006, 0.006),
        source="Song et al., paper Table 2; damper placement [unverified]",
    )


def en50318_reference() -> Pantograph:
    """EN 50318:2002 two-mass reference pantograph [unverified: as widely reproduced,
    not checked against the standard]: m1 = 7.2 kg (head), m2 = 15 kg, k1 = 4200 N/m,
    k2 = 50 N/m, c1 = 10 N s/m, c2 = 90 N s/m. No aerodynamic force; the static force
    is tuned (`sweep.pantograph.tuning`) so that the mean lands in 110-120 N; the default
    uplift here (120 N) is only a starting value."""
    return Pantograph(
        name="en50318",
        mass_kg=(7.2, 15.0),
        stiffness_N_m=(4200.0, 50.0),
        damping_Ns_m=(10.0, 90.0),
        uplift_N=120.0,
        aero_Ns2_m2=(0.0, 0.0),
        source="EN 50318:2002 reference model as widely reproduced [unverified]",
    )


def dsa380_like() -> Pantograph:
    """Three-mass pantograph after the 2015 benchmark-like set (docs/model.md#2015-benchmark-like-model)
    [unverified]: masses 6 / 9 / 7.5 kg and stiffnesses 160 / 15 500 / 7000 N/m.

    Reading of the order: the lists are taken bottom-up (lower frame first), so head-first
    this is m = (7.5, 9, 6) kg, k = (7000, 15500, 160) N/m: the head suspension
    (7000 N/m, head to upper frame) and the frame joint (15 500 N/m) are stiff, the
    lower frame sits on the soft 160 N/m spring to the car body (nearly height-independent
    static force, as in every pantograph). Damping is not given; chosen values
    [unverified]: c = (10, 10, 100) N s/m (light head and frame dampers, the main damper
    at the base). No aerodynamic force; the uplift (120 N) is a starting value to tune.
    """
    return Pantograph(
        name="dsa380_like",
        mass_kg=(7.5, 9.0, 6.0),
        stiffness_N_m=(7000.0, 15500.0, 160.0),
        damping_Ns_m=(10.0, 10.0, 100.0),
        uplift_N=120.0,
        aero_Ns2_m2=(0.0, 0.0, 0.0),
        source="2015 benchmark-like set (docs/model.md#2015-benchmark-like-model), order and damping [unverified]",
    )


EN50318_STATIC_FORCE_N = 115.0
"""Static contact force of the EN 50318 reference pantograph in the validation
(`sweep.validation`) [our choice: the summary gives only the 110-120 N range of the mean].
The model has no aerodynamic force, so the mean contact force over a run equals the static
force up to the frame spring times the mean head rise (k2 = 50 N/m: about 0.5 N per cm)
and the finite-run averages of the damper and inertia forces (`sweep.pantograph.tuning`).
115 N is the centre of the range the mean must land in, fixed before any run; it is
applied at the start of the run (1 m from the anchor), where the wire barely rises, so the
mean over the central spans, where the head rides higher, comes out a little lower.
Not adjusted afterwards."""

BENCHMARK2015_MEAN_FORCE_TARGET = "en50367_ac"
"""Static force of the pantograph in the 2015 benchmark-like runs: the EN 50367 AC mean-force
curve ``0.00097 v^2 + 70`` N (130.6 N at 250 km/h, 169.3 N at 320 km/h) [our choice: the
benchmark set's summary (docs/model.md#2015-benchmark-like-model) gives no static force;
this is the project's default mean-force target, the one the paper tunes to]."""

PRESETS = {"faiveley_cx": faiveley_cx, "en50318": en50318_reference, "dsa380_like": dsa380_like}


def pantograph_preset(name: str) -> Pantograph:
    """A preset by name (one of `PRESETS`)."""
    try:
        return PRESETS[name]()
    except KeyError:
        raise ValueError(f"unknown pantograph preset {name!r}; known: {', '.join(PRESETS)}") from None
