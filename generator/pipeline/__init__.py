"""The pipeline: load -> derive -> plan -> render -> compile -> install, and the output folder."""
