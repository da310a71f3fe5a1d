site_name: vsa_pin
site_description: Variable stiffness and series elastic actuated arms on Pinocchio
docs_dir: docs
site_dir: site
nav:
  - Home: index.md
  - Quickstart: quickstart.md
  - Spec reference: spec.md
  - Theory: theory.md
  - Controllers: controllers.md
  - Stiffness that a motor moves: via.md
  - Your own controller: own_controller.md
  - The paper's experiments: paper.md
  - Controllers meet reality: reality.md
  - Sweeps and robustness maps: sweeps.md
  - Contact with the environment: contact.md
  - Benchmarks: benchmarks.md
  - Design: design.md
  - API reference: api.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            show_source: false
            members_order: source
            show_signature_annotations: false
markdown_extensions:
  - tables
  - toc:
      permalink: true
