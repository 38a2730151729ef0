"""The model stage: numeric tree, the recursive and symbolic formulations, dynamic
parameters, the numeric reference."""
