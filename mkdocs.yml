# The documentation site: `pip install ".[docs]" && mkdocs build --strict` (CI builds it so).
# The pages are docs/*.md; the API reference (docs/api/) is read from the docstrings by
# mkdocstrings, statically (griffe), so building imports none of ftpf's dependencies.
# The docstrings' Sphinx roles (:class:`~ftpf.x.Y`, :func:`f`, ...) become links to their API
# entries, or code where no page shows the target: docs/hooks/rst_roles.py, a griffe extension.
site_name: ftpf
site_description: Fault-tolerant position-force control of constrained reconfigurable manipulators
docs_dir: docs
exclude_docs: |
  hooks/
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            # Sphinx roles (:class:`~ftpf.x.Y`, :func:`f`, ...) as cross-references or code
            extensions: [docs/hooks/rst_roles.py:RstRoles]
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            show_if_no_docstring: false
            docstring_options:
              warn_unknown_params: false
nav:
  - Home: index.md
  - Guide:
      - Conventions: conventions.md
      - Architecture: architecture.md
      - Scenario keys: scenario-keys.md
      - Reproducing the paper: reproduction.md
      - The paper's corrections: corrections.md
      - The ftc mode: ftc.md
      - Larger assemblies: assemblies.md
      - example-robot-data arms: robots.md
      - Campaigns: campaigns.md
      - Fault diagnosis: diagnosis.md
      - Design for fault tolerance: design.md
      - Contact, stops, friction, delay: contact.md
      - Viewing runs: viewer.md
      - On a real robot: realtime.md
  - API reference:
      - Running: api/running.md
      - Scenarios: api/scenario.md
      - Robots and dynamics: api/robots.md
      - Environments and faults: api/environment.md
      - Controllers: api/controllers.md
      - Real-time controller: api/realtime.md
      - Campaigns: api/campaign.md
      - Fault diagnosis: api/diagnosis.md
      - Design: api/design.md
      - Viewer and figures: api/viewer.md
      - Errors: api/errors.md
  - Changelog: changelog.md
