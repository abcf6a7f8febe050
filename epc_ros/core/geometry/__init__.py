"""Guiding-path geometry: curves, arc length, curvature, projection, learned paths."""
