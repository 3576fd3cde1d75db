# The documentation site: `pip install '.[docs]'` then `mkdocs build --strict` (offline) or
# `mkdocs serve`. tests/integration/test_docs.py builds it in strict mode.
site_name: cbfcert
site_description: Exact CBF certificates for the longitudinal controllers of connected automated trucks
docs_dir: docs
strict: true

theme:
  name: material
  font: false          # no Google Fonts: the site builds and reads offline
  features:
    - navigation.sections
    - content.code.copy

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - mkdocs-click

plugins:
  - search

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

nav:
  - Overview: index.md
  - Models and controllers: models.md
  - Critical distances: rho-models.md
  - Parameter file: parameter-file.md
  - Verification:
      - The verification problem: verification.md
      - Proof methods: proof-methods.md
      - Verdicts: verdicts.md
      - Certificate format: certificate.md
      - What verify-certificate trusts: trusted-base.md
      - Certificates for the implementation: implementation.md
  - Gain regions and charts: regions.md
  - Envelopes and repairs:
      - Envelopes, critical distances, repairs: envelopes-and-repairs.md
      - What the presets guarantee: what-the-presets-guarantee.md
  - Closed loop:
      - The closed-loop falsifier: closed-loop.md
      - Scenario files: scenario-format.md
  - PCC: pcc.md
  - Experiments: experiments.md
  - Reports: reports.md
  - Exit codes: exit-codes.md
  - Robustness and limits: robustness.md
  - CLI reference: cli.md
