# The documentation site: `mkdocs build --strict` (tests/e2e/test_docs.py runs it; a warning, such as a broken
# link or anchor, fails the build). Needs the docs extra: pip install -e ".[docs]".
site_name: exotask
site_description: Multitask recognition models (gait phase, terrain, ...) for lower-limb exoskeletons
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences:
      custom_fences:
        - name: mermaid
          class: mermaid
          format: !!python/name:pymdownx.superfences.fence_code_format

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            heading_level: 3
            members_order: source
            docstring_style: google

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - How-to guides:
      - Train on your own recordings: how-to/own-recordings.md
      - Calibrate for a new wearer: how-to/new-wearer.md
      - Several tasks on one backbone: how-to/joint-training.md
      - Add a task to a trained model: how-to/transfer.md
      - Deploy: how-to/deploy.md
      - Several processes or a GPU node: how-to/scaling.md
      - Reproduce the studies: how-to/experiments.md
      - Write a task plugin: how-to/write-a-task-plugin.md
      - Write a dataset reader: how-to/write-a-reader.md
      - Write a loss weighting: how-to/write-a-loss-weighting.md
  - Reference:
      - Command line: reference/cli.md
      - Configuration: reference/config.md
      - Data and the CSV format: reference/data-format.md
      - HuGaDB: data-hugadb.md
      - The method: reference/method.md
      - The run folder: reference/run-folder.md
      - Plugin API: reference/plugin-api.md
      - Architecture: architecture.md
      - Bad inputs: reliability.md
  - Results:
      - results/index.md
      - Synthetic data: results/synthetic.md
      - HuGaDB: results/hugadb.md
      - Benchmarks: results/benchmarks.md
      - Streaming benchmark: results/bench-stream.md
      - "Streaming on HuGaDB: a person never seen": results/bench-stream-hugadb.md
      - Graph latency: results/bench-graph.md
      - LiteRT and microcontrollers: results/bench-litert.md
      - Beside the field's estimators: results/peers.md
      - A new wearer, a new lab, terrain over time: results/personalisation.md
