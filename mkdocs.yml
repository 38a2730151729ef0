# The documentation site: `mkdocs build --strict` (extra `docs`: pip install ".[docs]").
# tests/project/test_docs.py builds it into a temporary folder, so a broken link, a missing
# page in the navigation or a Python reference that no longer resolves fails the suite.
site_name: ctcgen
site_description: Robot description -> verified, malloc-free C kernels for computed-torque control
docs_dir: docs
# The scripts that write pages and figures live beside them; they are not pages.
exclude_docs: |
  *.py
strict: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
      # GitHub's anchors (`--functions` -> ---functions), so that a link works on both
      slugify: !!python/object/apply:pymdownx.slugs.slugify {kwds: {case: lower}}
  - pymdownx.superfences
  - pymdownx.highlight
hooks:
  - docs/hooks.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          # paths: set by docs/hooks.py to the package as a wheel lays it out
          # (package-dir maps ctcgen onto generator/ and ctcgen.bindings onto bindings/)
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            heading_level: 3
            members_order: source
            show_signature_annotations: true
            separate_signature: true
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The description:
      - YAML description: description.md
      - URDF: urdf.md
      - xacro and standard input: xacro.md
      - MJCF: mjcf.md
      - Denavit-Hartenberg: dh.md
  - Commands: commands.md
  - C API: c-api.md
  - Python API: python-api.md
  - Simulation: simulation.md
  - Control laws: control.md
  - Identification: identification.md
  - Derivatives: derivatives.md
  - Firmware: firmware.md
  - C++ and CMake: integration.md
  - Performance: performance.md
  - Verification: verification.md
  - Architecture: architecture.md
