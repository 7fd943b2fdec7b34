site_name: corrkit
site_description: Dense correspondences between deformable 3D shapes
site_author: the corrkit authors
copyright: Copyright &copy; the corrkit authors, MIT licence
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - navigation.indexes
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      toggle: { icon: material/weather-night, name: Dark mode }
    - scheme: slate
      toggle: { icon: material/weather-sunny, name: Light mode }

# A page goes into this nav to appear in the sidebar; a page left out still builds (see
# validation below), so new pages never break the build. The API reference section is
# completed by docs/_ext/hooks.py with one page per public module of corrkit.
nav:
  - Home: index.md
  - Getting started:
      - Install: install.md
      - Command line: cli.md
      - Desktop app: app.md
  - Using corrkit:
      - Correcting a map: correction.md
      - Automatic matching (hypothesis search): auto_search.md
      - Point clouds and partial shapes: point_clouds.md
      - Batch matching and Dask clusters: batch.md
      - Library: library.md
      - Plugins: plugins.md
  - How it works:
      - Architecture: architecture.md
      - Method notes: method.md
      - IFM: ifm.md
      - Scale invariance and degenerate maps: scale_invariance.md
      - Large meshes: large_meshes.md
  - Results: results.md
  - Studies:
      - studies/index.md
      - Automatic matching: studies/auto_search.md
      - Automatic matching, round 9 (coarse refinements): studies/auto_search_round9.md
      - Automatic matching, round 10 (confidence check): studies/auto10.md
      - Automatic matching, round 11 (a third finalist): studies/auto11.md
      - Escalation on low confidence (round 12): studies/auto12.md
      - A cheaper escalation, round 13 (not found): studies/esc13.md
      - Point clouds and partial shapes: studies/point_clouds.md
      - Vertex clouds with contacts, round 10 (partner repair): studies/pcpair10.md
      - Agreement weights on cloud Laplacians, rounds 12-13: studies/pc13.md
      - Partial cuts with two landmarks, round 9: studies/partial_round9.md
      - Fully spectral partial matching, round 10: studies/fspm10.md
      - Plane cuts, round 14 (a re-match along the cut): studies/plane14.md
      - Confidence on point clouds, round 14: studies/conf14.md
      - Vertex clouds whose limbs touch, round 15 (normals; nothing adopted): studies/pc15.md
      - Vertex clouds, round 16 (a noise gate for the normals, the choice by confidence): studies/cloud16.md
      - Vertex clouds, round 16 (the normals choice in the product): studies/wire16.md
      - Mixed partial pairs and cloud normals in the correction loop, round 17: studies/clouds17.md
      - Plane cuts with two landmarks, round 15 (branched starts): studies/plane15.md
      - Plane cuts, round 16 (keep-start, error near the cut; nothing adopted): studies/plane16.md
      - Plane cuts, round 17 (the near-cut slide and the area ratio; nothing adopted): studies/plane17.md
      - Plane cuts, round 17 (a density-robust area ratio; lost): studies/ratio17.md
      - Plane cuts, round 17 (a confirmation run of the area ratio with keep-start off; refuted): studies/confirm17.md
      - Correcting a map: studies/correction.md
      - Confidence, round 10 (rank loss, hires): studies/conf10.md
      - Suggestions, round 10 (look-ahead bound): studies/sugg10.md
      - Re-matching without flips, round 11: studies/rematch11.md
      - The first re-match after a Run, round 13: studies/flip13.md
      - IFM: studies/ifm.md
      - Desktop app speed: studies/app_speed.md
      - Desktop app, a new user's audit: studies/app_audit.md
      - Command line, a new user's pass (round 12): studies/users12.md
      - Desktop app, the correction workflow as a new user (round 13): studies/app13.md
      - Desktop app, the correction workflow on real data (round 15): studies/user15.md
      - Partial scans, point-cloud files and batch as a new user (round 16): studies/user16.md
      - Desktop app, the leftovers of round 16 (banner, unmatched source, start hint; round 17): studies/app17.md
      - Results, full record: studies/results.md
      - Eigensolvers: studies/scale_eigensolvers.md
      - Scale runs (one core): scale.md
      - Code standards pass: studies/code_standards.md
      - Review of round 10-11 product changes: studies/review11.md
      - Review of round 12-13 product changes: studies/review13.md
      - Leftover defects of rounds 12-13 (round 14): studies/fix14.md
      - Review of round 14 product changes: studies/review14.md
      - Review of round 15 product changes: studies/review15.md
      - Review of round 16 product changes: studies/review16.md
      - Review of round 17 product changes: studies/review17.md
      - The app's errors against ground truth, once per map (round 14): studies/err14.md
      - Leftover defects (round 15): studies/fix15.md
      - Code health, warnings on threads and files split (round 16): studies/tidy16.md
      - Code health, helper-thread warnings, a batch stop flag, test time (round 17): studies/tidy17.md
      - Cancel during the search, file splits (round 12): studies/tidy12.md
  - Reference:
      - File formats and index conventions: formats.md
      - Reliability: reliability.md
      - API reference:
          - api/index.md

not_in_nav: |
  /bench/*.md

exclude_docs: |
  /_ext/

validation:
  nav:
    omitted_files: info
    not_found: warn
    absolute_links: info
  links:
    not_found: warn
    anchors: warn
    absolute_links: info
    unrecognized_links: info

hooks:
  - docs/_ext/hooks.py

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.highlight:
      anchor_linenums: true
  - pymdownx.inlinehilite

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            extensions:
              - docs/_ext/sphinx_roles.py
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            signature_crossrefs: false
            heading_level: 2
