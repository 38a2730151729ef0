"""The control stage: gains from a settling time, the laws' numeric parts, robust bounds,
adaptive settings, rates."""
