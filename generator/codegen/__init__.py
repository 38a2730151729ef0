"""The code-generation stage: the kernel table, CasADi Functions and C, the manifest and
rendering."""
