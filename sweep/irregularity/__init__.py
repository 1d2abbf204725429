"""Contact-wire irregularity pipeline (paper §2 and §3.3, steps 1–2).

    record (CSV / Parquet)  -> records.read_record -> records.clean_record
    -> uniform grid, minus the design height (pipeline.irregularity_from_record)
    -> zero-phase low-pass (filtering) -> Welch PSD and peak table (psd)
    -> values at dropper and steady-arm chainages (keypoints) -> TCUD targets

Stochastic realisations (stochastic): a PSD model fitted to a record, drawn by spectral
representation, then processed like a record; or (span_locked, ``stochastic_model =
"span_locked"``) the record's mean bay and span shapes, random per-span shapes and a
stationary residual drawn the same way. As-built dropper positions (as_built,
``dropper_position_std_m``): each realisation's droppers moved by a truncated Gaussian, the
key points taken there. `pipeline.keypoint_targets` is the entry point TCUD uses;
`sweep.cli.irregularity` is the ``pantosweep irregularity`` command.
"""
