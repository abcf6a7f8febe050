"""File formats read by the core: YAML sources with line numbers, guiding-path files."""
