# The documentation site: `make docs` builds it into site/ (strict: a broken link or a missing
# reference fails the build). The pages are docs/; the API reference comes from the docstrings.
site_name: fleet
site_description: Autonomous mobile agents learning obstacle avoidance with tabular SARSA, one onboard computer per agent, over Eclipse Zenoh.
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features: [navigation.sections, content.code.copy]
nav:
  - Home: index.md
  - User's guide: guide.md
  - The paper and its reading: paper.md
  - Architecture: architecture.md
  - Protocol: protocol.md
  - File formats: formats.md
  - Learners and RL environments: learners.md
  - Baggage handling: baggage.md
  - Clusters: cluster.md
  - Performance: performance.md
  - Results: results/report.md
  - Congestion study: results/congestion/report.md
  - Throughput (baggage carts): results/throughput/report.md
  - API reference: api.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          # fleet's rooms are folders mapped onto fleet.* at install (pyproject's package-dir):
          # `make docs` links them into build/apisrc/fleet/ for the static reader
          paths: [build/apisrc]
          options:
            show_source: false
            show_root_heading: true
            members_order: source
            docstring_style: sphinx
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences:
      custom_fences:
        - name: mermaid
          class: mermaid
          format: !!python/name:pymdownx.superfences.fence_code_format
validation:
  links:
    not_found: warn
    anchors: warn
    absolute_links: ignore
    unrecognized_links: warn
