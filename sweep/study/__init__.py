"""Parameter studies: grid and sampled dimensions of a sweep."""
