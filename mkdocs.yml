site_name: ftws
site_description: Global fault-tolerant workspace maps of robot manipulators, computed in JAX
docs_dir: docs
exclude_docs: |
  hooks.py
strict: true
theme:
  name: mkdocs
  navigation_depth: 3
hooks:
  - docs/hooks.py
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_signature_annotations: true
            separate_signature: true
            heading_level: 3
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            merge_init_into_class: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Concepts: concepts.md
  - Capabilities:
      - Max-K curves: curves.md
      - Fault-tolerant regions and paths: regions.md
      - Locked-joint FTWS (planar): locked.md
      - Spatial cross-sections: spatial.md
      - 'Viewing a map in 3-D (browser)': viewer.md
      - Critical values: critical.md
      - Task-specific fault tolerance: task.md
      - Gough-Stewart platforms: platforms.md
      - Designs, catalog, robot files: designs.md
      - 'Optimal Jacobians for any m, n': optimal.md
      - 'Real arms: DH conventions, joint limits': real-arms.md
      - Raw measures: measures.md
  - Command line: cli.md
  - Result files (HDF5): hdf5.md
  - Performance: performance.md
  - Reproducing the papers: papers.md
  - 'What of the papers is reproduced': reproduction.md
  - What is guaranteed: guarantees.md
  - Examples: examples.md
  - API reference: api.md
  - Adding a map: adding-a-map.md
  - Contributing: contributing.md
