site_name: BlanketGen
site_description: Synthetic blanket occlusion for motion-capture datasets
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences:
      custom_fences:
        - name: mermaid
          class: mermaid
          format: !!python/name:pymdownx.superfences.fence_code_format
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Commands:
      - augment: commands/augment.md
      - composite: commands/composite.md
      - demo: commands/demo.md
      - synth: commands/synth.md
      - report: commands/report.md
      - preview: commands/preview.md
      - evaluate: commands/evaluate.md
      - baseline: commands/baseline.md
      - export: commands/export.md
      - convert: commands/convert.md
      - survey: commands/survey.md
      - protocol: commands/protocol.md
      - annotate: commands/annotate.md
  - Datasets:
      - Sequence format: datasets/sequence-format.md
      - Fit3D: datasets/fit3d.md
      - SLP: datasets/slp.md
  - Reference:
      - Outputs: reference/outputs.md
      - Configuration: reference/configuration.md
  - Body models: body-models.md
  - Two paths and backends: backends.md
  - Scaling: scaling.md
  - Architecture: architecture.md
  - Validation: validation.md
  - Development: development.md
