site_name: mocosim
site_description: Robot motion-control laws as FMI co-simulation units, recorded to MCAP, validated from the logs, viewed in rerun.
docs_dir: docs
site_dir: site
theme:
  name: material
  features: [navigation.sections, content.code.copy]
markdown_extensions:
  - tables
  - admonition
  - toc
  - pymdownx.arithmatex:   # \( \) and $$ $$ (a lone $ is never math: paths and shell variables have them)
      generic: true
      inline_syntax: [round]
      block_syntax: [dollar, square]
extra_css:
  - css/extra.css
  - https://unpkg.com/katex@0.16.11/dist/katex.min.css
extra_javascript:
  - js/katex.js
  - https://unpkg.com/katex@0.16.11/dist/katex.min.js
  - https://unpkg.com/katex@0.16.11/dist/contrib/auto-render.min.js
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [build/layout]   # the installed layout (scripts/layout.py): package-dir is not followed
          options:
            docstring_style: google
            show_source: false
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
            show_if_no_docstring: false
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Scenarios: scenarios.md
  - Scenario keys: scenario-keys.md
  - The log: log.md
  - Laws: laws.md
  - Laws and blocks (reference): blocks.md
  - Checks and the gate: checks.md
  - Timing (jitter, losses, overruns): timing.md
  - Validate your own controller: own-controller.md
  - Claims: claims.md
  - Batch runs: batch.md
  - Reliability and security: reliability.md
  - Interoperability: interop.md
  - Benchmarks: benchmarks.md
  - Mutation testing: mutation.md
  - Python API: api.md
  - Layout and design notes: design.md
