"""docs/outputs.md lists every file the commands write (it once claimed to and did
not): each command runs on small inputs, and every file it writes must match a name that
docs/outputs.md spells in backticks (``<...>``, ``NAME``-like capitals and ``*`` as
wildcards; a name with a directory may match the file's path or its name alone)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from helpers import RECORD, pantograph_sample, tiny_scenario, write

from sweep.cli.app import run

REPO = Path(__file__).resolve().parents[1]
STOCHASTIC = 'source = "stochastic"\nstochastic_model = "span_locked"\nn_realisations = 3\nseed = 1'


def documented_patterns() -> list[re.Pattern]:
    text = (REPO / "docs" / "outputs.md").read_text()
    out = []
    for token in set(re.findall(r"`([^`\s]+)`", text)):
        token = token.strip("/").removeprefix("DIR/")
        if not re.search(r"[./_]", token):
            continue
        rx = re.escape(token)
        rx = re.sub(r"<[^>]*>|\\\*|(?<![A-Za-z])[A-Z][A-Z_]*(?![a-z])", ".+", rx.replace(r"\<", "<").replace(r"\>", ">"))
        out.append(re.compile(rx))
    return out


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """Every file the commands write, relative to their output directory."""
    d = tmp_path_factory.mktemp("outputs")
    plain = write(d / "plain.toml", tiny_scenario((250,), ("ideal", "tcud", "rigid")))
    mc = write(d / "mc.toml", tiny_scenario((250,), ("ideal", "tcud")).replace('source = "record"', STOCHASTIC))
    grid = write(d / "grid.toml", tiny_scenario((250,), ("ideal", "tcud"),
                                                extra='[sweep.grid]\n"dynamics.contact_stiffness_N_m" = [45000, 55000]\n'))
    sampled = write(d / "sampled.toml", tiny_scenario((250,), ("tcud",), extra=pantograph_sample(n=4, extra="precision = { half_width = 0.5, max_n = 8 }")))
    commands = [
        ["run", str(plain), "--out", str(d / "plain")], ["report", str(d / "plain")],
        ["run", str(mc), "--out", str(d / "mc")], ["report", str(d / "mc")],
        ["run", str(grid), "--out", str(d / "grid")], ["report", str(d / "grid")],
        ["run", str(sampled), "--out", str(d / "sampled")], ["sensitivity", str(d / "sampled"), "--resamples", "20"],
        ["shape", str(plain), "--out", str(d / "shape")],
        ["irregularity", RECORD, "--scenario", str(mc), "--out", str(d / "irr")],
    ]
    for cmd in commands:
        assert run(cmd) in (0, 1), cmd
    files = set()
    for top in ("plain", "mc", "grid", "sampled", "shape", "irr"):
        files |= {p.relative_to(d / top).as_posix() for p in (d / top).rglob("*") if p.is_file()}
    return files


def test_every_file_a_command_writes_is_in_outputs_md(written):
    patterns = documented_patterns()
    missing = sorted(f for f in written if not any(p.fullmatch(f) or p.fullmatch(f.rsplit("/", 1)[-1])
                                                   for p in patterns))
    assert "precision.json" in written and "span_model.json" in written and "report/report.html" in written
    assert not missing, "written but not in docs/outputs.md:\n" + "\n".join(missing)
