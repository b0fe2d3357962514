# The documentation site: `make docs` (mkdocs build --strict, warnings are errors; tests/test_docs.py builds it
# and runs the examples it shows). The API reference is read from the docstrings by mkdocstrings.
site_name: piezo-smc
site_description: SMC + disturbance-observer control of a piezo stage, as op-amp circuits (ngspice) and as DSP code
docs_dir: docs
site_dir: site
# Pulled into speed.md by a snippet (scripts/benchmark.py writes it), not a page of its own.
exclude_docs: |
  speed_profile.md
nav:
  - Home: index.md
  - What it finds: findings.md
  - Command line: cli.md
  - User guide: guide.md
  - Examples: examples.md
  - API reference: api.md
  - Background:
      - The design rule: design.md
      - The analog circuit: analog.md
      - The DSP: dsp.md
      - The DSP law as C code: codegen.md
      - Calibration: calibration.md
      - The report: report.md
      - The frequency domain: frequency.md
      - Liu et al. (2005): liu.md
      - Disturbance rejection: disturbance.md
      - Layers and installed names: layers.md
      - Speed, where a run's time goes: speed.md
      - Speed against the peers, and its history: performance.md
markdown_extensions:
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
