# `make docs`: the user guide (docs/*.md) and the API reference (docs/api/, from the docstrings),
# built with --strict (a warning fails the build). mkdocs-material and mkdocstrings[python] were
# chosen over Sphinx + numpydoc because the guide is Markdown already and stays readable where it
# is, and because the docstrings are prose in which reST would read `|ΔT|` as a substitution and
# `*` as emphasis (errors under Sphinx -W); griffe reads the docstrings without importing the code.
site_name: linewalk
site_description: Digital twin and thermal-aware braking control for power-line inspection robots
docs_dir: docs
site_dir: build/site
# the table generator and the griffe extension are code, not pages
exclude_docs: |
  api/*.py
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
validation:
  nav:
    omitted_files: warn
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
plugins:
  - search
  - autorefs
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            extensions:
              - docs/api/griffe_roles.py:SphinxRolesAsCode
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            heading_level: 3
nav:
  - Home: index.md
  - User guide:
      - Architecture: architecture.md
      - Glossary and units: glossary.md
      - Models: models.md
      - Parameters: parameters.md
      - Safety and the check: safety.md
      - Control beyond the paper: control.md
      - Calibration: calibration.md
      - Batch engine: batch.md
      - Sweeps: sweep.md
      - Telemetry: telemetry.md
      - Ground station: ground-station.md
  - API reference:
      - The Python API: api/index.md
      - Results: api/results.md
      - The trace's columns and codes: api/trace.md
      - Missions and parameters: api/mission.md
      - Modules the guide names: api/modules.md
