"""Regenerate the key tables of docs/scenarios.md (between ``<!-- keys:begin -->`` and
``<!-- keys:end -->``) from the scenario schema (`sweep.scenario.keys`, the same tables as
``pantosweep keys --markdown``); the text around the markers is kept.

    .venv/bin/python docs/gen_scenarios.py           # rewrite docs/scenarios.md
    .venv/bin/python docs/gen_scenarios.py --check   # exit 1 when it is out of date

tests/test_cli_keys.py fails when the committed file differs from the generator's output.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "scenarios.md"


def main(argv: list[str]) -> int:
    sys.path.insert(0, str(ROOT))
    from sweep.scenario.keys import markdown, replace_generated

    text = DOC.read_text(encoding="utf-8")
    new = replace_generated(text, markdown())
    if "--check" in argv:
        if new != text:
            print(f"{DOC.relative_to(ROOT)} is out of date: run python docs/gen_scenarios.py", file=sys.stderr)
            return 1
        return 0
    if new != text:
        DOC.write_text(new, encoding="utf-8")
        print(f"wrote {DOC.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
