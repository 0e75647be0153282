# Documentation of tether_sim: `make lint` builds it with `mkdocs build --strict` into build/site.
site_name: tether_sim
site_description: Resonated libration of a tethered subsatellite, as a ROS 2 package and a Python library
docs_dir: docs
site_dir: build/site
theme:
  name: mkdocs
  navigation_depth: 3
# The tables of topics, QoS and parameters and the reference bag's numbers are generated at build time.
hooks:
  - docs/hooks.py
exclude_docs: |
  *.py
  data/
  img/*.json
strict: true
validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
  - admonition
nav:
  - Home: index.md
  - Install: install.md
  - Physics and numerics: physics.md
  - Extended model: extended-model.md
  - ROS 2 nodes: nodes.md
  - Recording and replay: recording.md
  - Studies: studies.md
  - Control: control.md
  - Visualisation: visualisation.md
  - Library API: api.md
  - Troubleshooting: troubleshooting.md
  - Design decisions: design-decisions.md
  - Development: development.md
