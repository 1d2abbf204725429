"""Local catenary defects: broken and mis-adjusted droppers, hard spots, local height faults,
worn contact wire (`model`: the kinds and their checks; `install`: built into a static
state)."""
