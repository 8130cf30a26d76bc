site_name: schuler-jax
site_description: API reference and worked studies of schuler-jax, a differentiable JAX simulator of Schuler-tuned gyro verticals.
site_author: schuler-jax developers

strict: true  # every warning fails the build (CI runs `mkdocs build --strict` too)
validation:  # and these are warnings: a page left out of the nav, a broken link
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

theme:
  name: material
  features:
    - navigation.sections  # nav groups shown as sections on the left
    - toc.integrate  # the page's table of contents sits in the left bar
    - header.autohide
  palette:
    - scheme: default
      primary: white
      accent: amber
      toggle:
        icon: material/weather-night
        name: Switch to dark mode
    - scheme: slate
      primary: black
      accent: amber
      toggle:
        icon: material/weather-sunny
        name: Switch to light mode
  icon:
    logo: material/compass-outline
  custom_dir: docs/_overrides  # a download button on the notebook pages

extra_javascript:
  # MathJax is read by the reader's browser; the build itself needs no network.
  - _static/mathjax.js
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js

extra_css:
  - _static/custom.css

markdown_extensions:
  - pymdownx.arithmatex:  # $...$ in pages and docstrings, typeset by MathJax
      generic: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.details  # the `??? cite "References"` blocks of the docstrings
  - admonition
  - tables
  - toc:
      permalink: "¤"
      toc_depth: 3  # page sections and public objects; not their methods

exclude_docs: |
  _overrides/
  notebooks/figures/
  notebooks/.ipynb_checkpoints/
  check_api_coverage.py
  griffe_extensions.py

plugins:
  - search
  - mkdocs-jupyter:
      include: ["*.ipynb"]
      execute: false  # render the committed outputs; the tests execute them
      include_source: true  # a download link to each notebook
      cache: false  # nothing written into the work tree
      ignore_h1_titles: true  # the nav names below, not the long notebook titles
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          options:
            # The docstrings are Markdown (diffrax's dialect: **Arguments:** lists,
            # $...$, ??? cite blocks), not Google or NumPy sections.
            docstring_style: null
            extensions:
              - docs/griffe_extensions.py:UnitBrackets  # `[-90, 90] [deg]` is no link
              - docs/griffe_extensions.py:EquinoxInit  # signatures of fields-only Modules
            # Static analysis: importing every module would also run
            # schuler_jax/__main__.py, the command line.
            force_inspection: false
            heading_level: 3  # pages group objects under ## sections
            inherited_members: false  # AbstractMotion's methods once, not on every motion
            members_order: source
            merge_init_into_class: true  # the class docstring documents __init__
            show_bases: false
            show_if_no_docstring: false
            show_overloads: false
            show_root_heading: true
            show_root_full_path: false
            show_signature_annotations: true
            separate_signature: true
            show_source: false
            show_symbol_type_heading: true
            show_symbol_type_toc: true

nav:
  - Home: index.md
  - Carrier motion:
      - api/earth.md
      - api/motions.md
      - api/perturbations.md
  - api/spectra.md
  - Gyro-pendulum:
      - api/design.md
      - api/closed_forms.md
  - Models:
      - api/linear.md
      - api/nonlinear.md
      - api/comparison.md
  - Design:
      - api/objectives.md
      - api/optimisation.md
      - api/studies.md
      - api/robust.md
  - api/voyage.md
  - api/freefall.md
  - api/plotting.md
  - api/float64.md
  - Notebooks:
      - The 84-minute myth: notebooks/01_84_minute_myth.ipynb
      - Linear response on a ship: notebooks/02_linear_response_ship.ipynb
      - Nonlinear against linear: notebooks/03_nonlinear_vs_linear.ipynb
      - Design optimisation: notebooks/04_design_optimisation.ipynb
      - Parameter studies: notebooks/05_parameter_studies.ipynb
      - Free fall on the rotating Earth: notebooks/06_free_fall.ipynb
      - Real instruments: notebooks/07_real_instruments.ipynb
      - Robust design: notebooks/08_robust_design.ipynb
      - Replaying a voyage log: notebooks/09_voyage_replay.ipynb
