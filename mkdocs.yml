# The docs site: python -m mkdocs build --strict (pip install -e ".[docs]"). The pages are the
# Markdown files of docs/ as they are; docs/hooks/sphkit_site.py makes the home page from README.md,
# serves the repository files that pages link to, and runs every example coarsely for its
# picture (SPHKIT_DOCS_EXAMPLES=committed shows the committed pictures instead: quicker).
site_name: sphkit
site_description: Smoothed particle hydrodynamics in 2D where every piece of physics is a plugin
docs_dir: docs
site_dir: site
strict: true
# only the hooks stay out of the site: a page's link to an excluded file is merely an INFO
# line in mkdocs 1.6, so the data and scripts that pages link to are served as they are
exclude_docs: |
  hooks/
validation:
  omitted_files: info
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    - scheme: default
markdown_extensions:
  - admonition
  - pymdownx.details
  - pymdownx.superfences
  - tables
  - toc:
      permalink: true
hooks:
  - docs/hooks/sphkit_site.py
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            extensions:
              - docs/hooks/rst_docstrings.py:RstToMarkdown
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            signature_crossrefs: false
            show_if_no_docstring: false
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Examples: examples.md
  - A scene of your own: geometry.md
  - Using sphkit:
      - Configuration reference: config.md
      - Looking at a run: visualise.md
      - Probes: probes.md
      - Rheology models: rheology.md
      - Studies: studies.md
      - Choosing speed or accuracy: speed_accuracy.md
      - Stability maps: stability.md
      - Health checks: health.md
      - Output: output.md
      - Continuing a run: continue.md
      - Trust and bad input: trust.md
  - Schemes:
      - WCSPH: schemes/wcsph.md
      - ISPH (three-step): schemes/isph.md
  - Validation:
      - validation/README.md
      - Dam break, tank, Taylor-Green (WCSPH): validation/wcsph.md
      - Taylor-Green convergence: validation/taylor_green.md
      - Dam-break convergence: validation/dam_break_convergence.md
      - Channel flows: validation/channel_flows.md
      - ISPH: validation/isph_validation.md
      - Submarine landslides: validation/landslide.md
      - Two fluids at rest: validation/two_fluids.md
      - Lid-driven cavity: validation/lid_driven_cavity.md
  - Benchmarks: benchmarks.md
  - What the corrections cost: option_costs.md
  - Writing plugins: plugins.md
  - API reference:
      - api/index.md
      - Running: api/running.md
      - Plugin API: api/plugin-api.md
      - Post-processing: api/post.md
      - Conformance kit: api/testing.md
