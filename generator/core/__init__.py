"""Helpers every stage may use: errors, return codes, restricted expressions, files,
progress, spatial algebra, the settling constant."""
