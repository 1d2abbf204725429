"""``pantosweep validate en50318|benchmark2015 [--out DIR]``: reference-model validation.

``en50318`` runs the EN 50318:2002 reference model at 250 and 300 km/h and prints, per speed
and quantity, the simulated value, the acceptance range and pass/FAIL; it exits 0 only when
every quantity passes (1 otherwise). ``benchmark2015`` runs the 2015 benchmark-like model at
250 and 320 km/h and prints its statistics (no ranges; exit 0 unless a case fails).

Both write into DIR (default ``results/validation``):

- ``<model>.parquet``: model, speed_kmh, quantity, value, low, high, passed (one row per
  speed and quantity; low/high NaN and passed null without ranges), with the run's
  provenance (backend, numerics, dynamic settings) under the schema metadata key
  ``pantosweep``;
- ``<model>_contact_force_<speed>kmh.png``: the contact force along the run.

The numerical settings default to the converged ones (`sweep.validation.VALIDATION_NUMERICS`);
``--contact-element-m``, ``--messenger-element-m`` and ``--time-step-ms`` change them (the
printed header always says which were used).
"""

from __future__ import annotations

import math
from pathlib import Path

import typer

from sweep.cli.base import TYPER_SETTINGS, VERBOSE_HELP, app
from sweep.errors import InputError

validate_app = typer.Typer(
    name="validate",
    help="Validate the dynamics against reference models (EN 50318:2002, 2015 benchmark-like).",
    **TYPER_SETTINGS,
)
app.add_typer(validate_app, name="validate", short_help="Validate the dynamics against reference models.")

_BACKEND_HELP = "Dynamics backend: taichi (batched kernels), numpy (their twin) or reference (full nonlinear, slow)."


def _fmt(v: float, q: str) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "nan"
    return f"{v:.2f}" if q == "contact_loss_pct" else f"{v:.1f}"


def _run(model: str, out: Path, backend: str, arch: str, contact_element_m: float | None,
         messenger_element_m: float | None, time_step_ms: float | None, figures: bool,
         verbose: bool = False) -> None:
    from dataclasses import replace

    from kernels.runtime import ArchUnavailableError, set_verbose  # (taichi itself is imported only by init)

    set_verbose(verbose)
    from sweep.dynamics.batch import BACKENDS
    from sweep.io import provenance, write_parquet_atomic
    from sweep.validation import VALIDATION_NUMERICS, run_validation

    if backend not in BACKENDS:
        raise InputError(f"--backend {backend!r}: expected one of {', '.join(BACKENDS)}")
    num = VALIDATION_NUMERICS
    for name, val in (("contact_element_m", contact_element_m), ("messenger_element_m", messenger_element_m),
                      ("time_step_ms", time_step_ms)):
        if val is not None and not val > 0:
            raise InputError(f"--{name.replace('_', '-')} = {val}: expected a number > 0")
    if contact_element_m is not None:
        num = replace(num, contact_element_m=contact_element_m)
    if messenger_element_m is not None:
        num = replace(num, messenger_element_m=messenger_element_m)
    if time_step_ms is not None:
        num = replace(num, time_step_s=time_step_ms * 1e-3)
    try:
        res = run_validation(model, backend=backend, arch=arch, numerics=num)
    except ImportError as err:
        raise InputError(f"backend {backend!r} is not available here ({err}); try --backend reference") from err
    except ArchUnavailableError as err:
        raise InputError(f"--arch {arch}: {err}") from err

    m = res.model
    lo, hi = res.info["analysis_window_m"]
    first, last = m.dynamics.analysis_spans
    typer.echo(f"{m.title} ({m.reference})")
    typer.echo(f"  backend {res.backend}; {num.label()}")
    typer.echo(f"  run {res.info['run_m'][0]:g}-{res.info['run_m'][1]:g} m; analysis spans {first + 1}-{last + 1} "
               f"({lo:g}-{hi:g} m), 0-20 Hz; steady-arm stiffness {res.settings.steady_arm_stiffness_N_m:.1f} N/m; "
               f"Rayleigh {res.settings.rayleigh_alpha_1_s:g} 1/s, {res.settings.rayleigh_beta_s:g} s; "
               f"K_s {res.settings.contact_stiffness_N_m:g} N/m")
    for r in res.runs:
        status = "" if r.ok else f"  FAILED: {r.result.error}"
        typer.echo(f"  {r.speed_kmh:g} km/h: static force {r.static_force_N:.1f} N{status}")
    typer.echo("")
    has_ranges = res.has_ranges
    head = f"{'speed':>6}  {'quantity':<17}{'value':>9}"
    typer.echo(head + (f"  {'range':<16}result" if has_ranges else ""))
    for row in res.table.itertuples(index=False):
        line = f"{row.speed_kmh:>6g}  {row.quantity:<17}{_fmt(row.value, row.quantity):>9}"
        if has_ranges:
            rng = f"{row.low:g} .. {row.high:g}"
            line += f"  {rng:<16}{'pass' if bool(row.passed) else 'FAIL'}"
        typer.echo(line)
    typer.echo("")

    meta = provenance(
        command=f"validate {model}", model=m.name, backend=res.backend, arch=arch,
        numerics={"contact_element_m": num.contact_element_m, "messenger_element_m": num.messenger_element_m,
                  "time_step_s": num.time_step_s},
        dynamics={"rayleigh_alpha_1_s": res.settings.rayleigh_alpha_1_s,
                  "rayleigh_beta_s": res.settings.rayleigh_beta_s,
                  "contact_stiffness_N_m": res.settings.contact_stiffness_N_m,
                  "steady_arm_stiffness_N_m": res.settings.steady_arm_stiffness_N_m},
        info=res.info, wall_s=res.wall_s,
    )
    out.mkdir(parents=True, exist_ok=True)
    write_parquet_atomic(res.table, out / f"{m.name}.parquet", meta)
    if figures:
        from sweep.validation.plots import plot_all

        plot_all(res, out)
    typer.echo(f"written to {out} ({res.wall_s:.1f} s)")

    failed_cases = [r for r in res.runs if not r.ok]
    if has_ranges:
        bad = res.failures
        if len(bad) == 0:
            typer.echo(f"all {len(res.table)} quantities inside the EN 50318 ranges")
            return
        names = ", ".join(f"{q} at {v:g} km/h" for v, q in zip(bad["speed_kmh"], bad["quantity"]))
        typer.echo(f"{len(bad)} of {len(res.table)} quantities outside the EN 50318 ranges: {names}", err=True)
        raise typer.Exit(1)
    if failed_cases:
        typer.echo(f"{len(failed_cases)} case(s) failed", err=True)
        raise typer.Exit(1)


def _register(model: str, doc: str, short_help: str) -> None:
    """One ``pantosweep validate MODEL`` command (both models take the same options)."""

    def command(
        out: Path = typer.Option(Path("results/validation"), "--out", "-o", metavar="DIR",
                                 help="Output directory (created if missing)."),
        backend: str = typer.Option("taichi", "--backend", help=_BACKEND_HELP),
        arch: str = typer.Option("cpu", "--arch", help="Taichi arch for the taichi backend: cpu or cuda."),
        contact_element_m: float = typer.Option(None, "--contact-element-m", help="Contact-wire element (m); default converged 0.125."),
        messenger_element_m: float = typer.Option(None, "--messenger-element-m", help="Messenger element (m); default converged 0.25."),
        time_step_ms: float = typer.Option(None, "--time-step-ms", help="Time step (ms); default converged 0.5."),
        figures: bool = typer.Option(True, "--figures/--no-figures", help="Write the contact-force PNGs."),
        verbose: bool = typer.Option(False, "--verbose", help=VERBOSE_HELP),
    ) -> None:
        _run(model, out, backend, arch, contact_element_m, messenger_element_m, time_step_ms, figures, verbose)

    command.__doc__ = doc
    validate_app.command(model, short_help=short_help)(command)


_register("en50318", """EN 50318:2002 reference model at 250 and 300 km/h against the acceptance ranges.

    Exit code 0 only when every quantity passes.""", "EN 50318:2002 reference model against its acceptance ranges.")
_register("benchmark2015", "2015 benchmark-like model at 250 and 320 km/h: statistics only (no ranges).",
          "2015 benchmark-like model: statistics only (no ranges).")
